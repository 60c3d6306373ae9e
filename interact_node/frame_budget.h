// A frame budget (--target-hz): what each kind of frame costs on this machine, learned
// from the frames before, and what fits in the time a frame has (docs/warping.md, "A
// frame budget"). Frames that can be exact (the split path's) are exact whatever they
// cost; the budget chooses among the others: a warp with as many traced rays as fit, or
// a full trace at the finest reduced resolution that fits, refined over the frames after.
#pragma once

#include <algorithm>
#include <cstddef>

#include "core/warp.h"

namespace splitray {

// The target rate of the window and of timed scripts: the budget is 1000 / rate ms.
inline constexpr double kDefaultTargetHz = 30.0;
// The share of the budget that is planned for; the rest is for the frame's other work
// (presenting it, the link) and for noise.
inline constexpr double kPlannedShare = 0.85;
// A new measurement's weight in the moving averages.
inline constexpr double kCostWeight = 0.25;
// Before a cost is measured: a traced pixel at depth 3 on a slow core, and what a warp
// costs a pixel besides its rays.
inline constexpr double kFirstPixelNs = 2000.0;
inline constexpr double kFirstWarpPixelNs = 40.0;

// While the camera moves, a warp or a reduced-resolution trace, whichever is predicted
// nearer the full trace (docs/warping.md, "Warp or reduced trace"). A warp's error grows
// with `left_share`, the share of its pixels whose predicted change it leaves as it was
// (too few rays for them), times `distance_deg`, its distance from its source in degrees
// of turn; a reduced trace's with `block_deg`, the angle a block of it spans. Measured (the
// demo and the mirror scene, 640x360 and 1280x720, depth 3), the two are equal where that
// product is kCoarseEqual times the block's angle squared.
inline constexpr double kCoarseEqual = 1.2;  // per square degree
bool reduced_trace_is_nearer(double left_share, double distance_deg, double block_deg);

// An exponential moving average, with a first guess until the first value.
class Ema {
 public:
  explicit Ema(double guess) : value_(guess) {}
  void add(double v) {
    value_ = measured_ ? value_ + kCostWeight * (v - value_) : v;
    measured_ = true;
  }
  double value() const { return value_; }
  bool measured() const { return measured_; }

 private:
  double value_;
  bool measured_ = false;
};

class FrameBudget {
 public:
  // `ms`: the time a frame has (0: no budget: every frame as exact as it can be).
  explicit FrameBudget(double ms = 0.0) : ms_(ms) {}
  double ms() const { return ms_; }
  // The time the frame's other work takes (the window's presenting it), off the plan.
  void set_other_ms(double ms) { other_ms_ = std::max(ms, 0.0); }
  bool on() const { return ms_ > 0.0; }
  double planned_ms() const { return std::max(kPlannedShare * ms_ - other_ms_, 0.25 * ms_); }

  // What was measured: a trace (full, reduced, or tiles of one) of `pixels` pixels that
  // took `ms`, of which `upsample_ms` went to upsampling a reduced one; a warp.
  void traced(double ms, std::size_t pixels, double upsample_ms = 0.0, std::size_t upsampled = 0);
  void warped(const WarpStats& s, std::size_t pixels);
  void upsampled(double ms, std::size_t pixels) { upsample_ns_.add(ms * 1e6 / static_cast<double>(pixels)); }
  double upsample_ms(std::size_t pixels) const { return static_cast<double>(pixels) * upsample_ns_.value() * 1e-6; }

  // The finest of kCoarseScales whose trace of a width x height frame fits `left_ms`
  // (the coarsest where none does).
  int coarse_scale(int width, int height, double left_ms) const;
  // Its predicted time.
  double coarse_ms(int width, int height, int scale) const;
  // How many tiles of full-resolution refinement fit `left_ms`.
  std::size_t tiles_that_fit(double left_ms) const;
  // What a warp may spend, given `left_ms` for it, and what it is predicted to take
  // besides its rays (its splat, resolve, O, fill).
  WarpBudget warp_budget(double left_ms) const;
  double warp_fixed_ms(std::size_t pixels) const;

  double pixel_ns() const { return pixel_ns_.value(); }

 private:
  double ms_;
  double other_ms_ = 0.0;
  Ema pixel_ns_{kFirstPixelNs};        // a traced pixel
  Ema upsample_ns_{5.0};               // a reduced trace's upsampled pixel
  Ema hole_ns_{kFirstPixelNs};         // a warp's traced hole
  Ema reshade_ns_{kFirstPixelNs};      // a warp's re-shaded or re-traced pixel
  Ema warp_pixel_ns_{kFirstWarpPixelNs};  // a warp's work besides its rays, per pixel
};

}  // namespace splitray
