// A view served by several precompute nodes, each a band of its tile rows (sort-first):
// the view's G-buffer made of its bands' G-buffers. The layout is tile-major and a band
// is whole rows of tiles, so each layer of the view is its bands' layers end to end, the
// tile starts moved on by the nodes of the bands above: the same bytes that one
// precompute of the whole view stores.
#pragma once

#include <memory>
#include <span>

#include "core/gbuffer.h"

namespace splitray {

// The view's G-buffer of `bands`, top first: each of the same camera, width, depth,
// selection, transforms and lights, the first starting at row 0 and each at the row the
// one above ends, the last ending at the view's bottom (state.view_height, band_top).
// Throws splitray::Error, naming what does not fit, otherwise. `recycle`, as precompute's.
std::shared_ptr<GBuffer> assemble_bands(std::span<const std::shared_ptr<const GBuffer>> bands,
                                        std::shared_ptr<GBuffer> recycle = nullptr);

}  // namespace splitray
