#include "core/coarse_trace.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "core/error.h"
#include "core/tiling.h"

namespace splitray {

void CoarseTrace::start(const Camera& camera, int width, int height, int scale, RayCounts* counts) {
  if (std::find(std::begin(kCoarseScales), std::end(kCoarseScales), scale) == std::end(kCoarseScales))
    throw Error("a reduced resolution of 1/" + std::to_string(scale) + " is not one of the scales traced");
  camera_ = camera;
  scale_ = scale;
  if (image_.width() != width || image_.height() != height) image_ = Image(width, height);
  order_.resize(tile_count(width, height));
  for (std::uint32_t t = 0; t < order_.size(); ++t) order_[t] = t;
  // Centre out: what a viewer looks at first is sharp first.
  auto distance = [&](std::uint32_t t) {
    const TileRect r = tile_rect(width, height, t);
    const float dx = 0.5f * static_cast<float>(r.x0 + r.x1 - width), dy = 0.5f * static_cast<float>(r.y0 + r.y1 - height);
    return dx * dx + dy * dy;
  };
  std::stable_sort(order_.begin(), order_.end(), [&](std::uint32_t a, std::uint32_t b) { return distance(a) < distance(b); });
  next_ = 0;
  upsample_ms_ = 0.0;
  if (scale == 1) {
    tracer_.render(camera, image_, counts);
    next_ = order_.size();
    return;
  }
  // One ray through each block's centre: the image of the same frustum at the reduced size,
  // approximate anyway (its rays in packets).
  const int lw = (width + scale - 1) / scale, lh = (height + scale - 1) / scale;
  if (low_.width() != lw || low_.height() != lh) low_ = Image(lw, lh);
  tracer_.render_approximate(camera, low_, counts);
  const auto t0 = std::chrono::steady_clock::now();
  upsample_bilinear(low_, image_);
  upsample_ms_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

std::size_t CoarseTrace::refine(std::size_t tiles, RayCounts* counts) {
  const std::size_t n = std::min(tiles, tiles_left());
  if (n > 0) tracer_.render_tiles(camera_, image_, std::span<const std::uint32_t>(order_).subspan(next_, n), counts);
  next_ += n;
  return tiles_left();
}

}  // namespace splitray
