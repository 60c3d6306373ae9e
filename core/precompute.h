// The precompute: R's ray trees for one camera and selection, traced once when the
// camera stops (or the selection changes, or an object of R moves).
#pragma once

#include <atomic>
#include <memory>
#include <vector>

#include "core/gbuffer.h"
#include "core/tracer.h"

namespace splitray {

// Traces every pixel against R = the scene without `selection` and stores the trees to
// `depth` (at most kMaxDepth). `selection` is sorted and made unique here.
// `recycle`, a G-buffer nobody else holds any more, lends its memory to the new one:
// fresh pages cost more than a tenth of the trace, and a session precomputes often.
// `rows`, a band of the view's tile rows: only those are traced, into a G-buffer of the
// band's size (width x rows.pixel_rows(height), state.view_height and band_top set) whose
// pixels are the view's, ray for ray; the default is the whole view.
// `cancel`, when it becomes true (set by another thread), stops the trace at the next tile:
// the result is then nullptr, never a part of a G-buffer.
std::shared_ptr<GBuffer> precompute(Scene& scene, const Camera& camera, int width, int height, int depth,
                                    std::vector<ObjectId> selection, RayCounts* counts = nullptr,
                                    std::shared_ptr<GBuffer> recycle = nullptr, TileRows rows = {},
                                    const std::atomic<bool>* cancel = nullptr);

// Sorted, unique, checked against the scene; throws splitray::Error.
std::vector<ObjectId> normalise_selection(const Scene& scene, std::vector<ObjectId> selection);

}  // namespace splitray
