#include "interact_node/frame_budget.h"

#include <algorithm>

#include "core/coarse_trace.h"
#include "core/tiling.h"

namespace splitray {

bool reduced_trace_is_nearer(double left_share, double distance_deg, double block_deg) {
  return left_share * distance_deg > kCoarseEqual * block_deg * block_deg;
}

void FrameBudget::traced(double ms, std::size_t pixels, double upsample_ms, std::size_t upsampled) {
  if (pixels > 0) pixel_ns_.add(std::max(ms - upsample_ms, 0.0) * 1e6 / static_cast<double>(pixels));
  if (upsampled > 0) upsample_ns_.add(upsample_ms * 1e6 / static_cast<double>(upsampled));
}

void FrameBudget::warped(const WarpStats& s, std::size_t pixels) {
  const std::uint64_t holes = s.retraced, shaded = s.reshaded + s.detail_traced;
  if (holes > 0) hole_ns_.add(s.holes_ms * 1e6 / static_cast<double>(holes));
  // A ray's cost is its loop's alone: the re-shade's choosing and spreading of blocks is
  // work besides the rays (counted in as if a ray's, a few rays would look dear, and get
  // fewer and fewer).
  if (shaded > 0) reshade_ns_.add(s.rays_ms * 1e6 / static_cast<double>(shaded));
  // Besides its rays: O's pass depends on O's size on screen, counted with the rest. A
  // new source's preparation is a cost of its own (prepare_ms), not of every warp.
  const double fixed = s.splat_ms + s.resolve_ms + s.o_ms + s.plan_ms + s.finish_ms + (s.reshade_ms - s.rays_ms);
  if (pixels > 0) warp_pixel_ns_.add(fixed * 1e6 / static_cast<double>(pixels));
}

double FrameBudget::coarse_ms(int width, int height, int scale) const {
  const double traced = static_cast<double>((width + scale - 1) / scale) * static_cast<double>((height + scale - 1) / scale);
  const double upsampled = scale > 1 ? static_cast<double>(width) * height : 0.0;
  return (traced * pixel_ns_.value() + upsampled * upsample_ns_.value()) * 1e-6;
}

int FrameBudget::coarse_scale(int width, int height, double left_ms) const {
  for (int s : kCoarseScales)
    if (coarse_ms(width, height, s) <= left_ms) return s;
  return kCoarseScales[std::size(kCoarseScales) - 1];
}

std::size_t FrameBudget::tiles_that_fit(double left_ms) const {
  const double tile_ms = static_cast<double>(kTileSize * kTileSize) * pixel_ns_.value() * 1e-6;
  return left_ms <= 0.0 ? 0 : static_cast<std::size_t>(left_ms / tile_ms);
}

double FrameBudget::warp_fixed_ms(std::size_t pixels) const {
  return static_cast<double>(pixels) * warp_pixel_ns_.value() * 1e-6;
}

WarpBudget FrameBudget::warp_budget(double left_ms) const {
  WarpBudget b;
  b.ms = left_ms;
  b.hole_ns = hole_ns_.value();
  b.reshade_ns = reshade_ns_.value();
  return b;
}

}  // namespace splitray
