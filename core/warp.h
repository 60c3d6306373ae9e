// Depth-image warping: while the camera moves away from the one a G-buffer was computed
// for, R's stored image is forward-warped to the current camera with its depth, holes are
// ray-traced exactly within a per-frame budget, and O is traced at the current camera and
// composited by depth. The one stage of splitray that approximates: reflections and
// refractions on warped pixels keep the old camera's view (see docs/warping.md), and the
// benchmark measures the error against the full trace.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "gbuffer.h"
#include "split_update.h"
#include "tracer.h"

namespace splitray {

struct WarpStats {
  std::uint64_t warped = 0;      // pixels covered by a warped sample
  std::uint64_t cracks = 0;      // empty pixels between samples of one surface, filled from them
  std::uint64_t holes = 0;       // pixels no sample reached (disocclusions, screen edges)
  std::uint64_t retraced = 0;    // holes ray-traced exactly for the current camera
  std::uint64_t filled = 0;      // holes over the budget, filled from neighbours
  std::uint64_t o_pixels = 0;    // pixels where O, traced at the current camera, is in front
  RayCounts rays;                // rays of the re-traced holes and of O
};

class Warper {
 public:
  // `budget`: how many holes a frame may ray-trace; the rest are filled.
  Warper(const Scene& scene, int depth, std::size_t budget);

  // Warps `source`, the last exact frame of `gbuffer`'s camera (its composite, so that
  // O's shadows and reflections on R come along), to `camera` (same image size). O's own
  // pixels in it (`classes`) are left out: O is traced at the current camera instead (the
  // instance set `o`, at its current transforms) and composited by depth. Holes are
  // traced exactly up to the budget. Writes the frame into `out`.
  WarpStats warp(const GBuffer& gbuffer, const Image& source, std::span<const PixelClass> classes,
                 const InstanceSet& o, const Camera& camera, Image& out);

  std::size_t budget() const { return budget_; }

 private:
  const Scene& scene_;
  Tracer full_;
  std::size_t budget_;
  std::vector<std::atomic<std::uint64_t>> zbuffer_;  // per target pixel: depth bits << 32 | source pixel
  std::vector<std::uint32_t> holes_;
  std::vector<std::uint8_t> hole_;  // per target pixel: 0 covered, 1 hole, 2 traced
  // The source's world positions, computed once per source (a camera motion warps the
  // same source many times).
  std::vector<glm::vec3> positions_;
  const GBuffer* positions_of_ = nullptr;
  Camera positions_camera_;
};

// PSNR in dB of `image` against `reference` on display values (sRGB-encoded, clamped to
// [0, 1]); infinity when they are equal.
double psnr(const Image& image, const Image& reference);

}  // namespace splitray
