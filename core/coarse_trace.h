// A full trace within a frame's budget (docs/warping.md, "A frame budget"): first at a
// reduced resolution, one ray a block of scale x scale pixels, bilinearly upsampled (as a
// renderer's navigation scale draws while the camera moves); then, while the camera holds,
// tiles at the full resolution a frame at a time, from the image's centre out, until the
// image is the full trace, bit for bit.
#pragma once

#include <cstdint>
#include <vector>

#include "core/image.h"
#include "core/tracer.h"

namespace splitray {

// The reduced resolutions tried, finest first: one ray a block of scale x scale pixels.
inline constexpr int kCoarseScales[] = {1, 2, 4, 8, 16};

class CoarseTrace {
 public:
  explicit CoarseTrace(const Tracer& tracer) : tracer_(tracer) {}

  // A new image of `camera`, `width` x `height`, at `scale` (one of kCoarseScales; 1 is
  // the full trace at once).
  void start(const Camera& camera, int width, int height, int scale, RayCounts* counts = nullptr);
  // Traces up to `tiles` more tiles at the full resolution; returns how many are left.
  std::size_t refine(std::size_t tiles, RayCounts* counts = nullptr);
  bool complete() const { return next_ == order_.size(); }
  std::size_t tiles_left() const { return order_.size() - next_; }
  std::size_t tiles() const { return order_.size(); }

  const Camera& camera() const { return camera_; }
  int scale() const { return scale_; }
  const Image& image() const { return image_; }
  bool started() const { return image_.width() > 0; }
  // The last start()'s time spent upsampling (ms).
  double upsample_ms() const { return upsample_ms_; }

 private:
  const Tracer& tracer_;
  Camera camera_;
  int scale_ = 1;
  Image low_, image_;
  std::vector<std::uint32_t> order_;  // the tiles, nearest the image's centre first
  std::size_t next_ = 0;              // order_[next_ ..] are still at the reduced resolution
  double upsample_ms_ = 0.0;
};

}  // namespace splitray
