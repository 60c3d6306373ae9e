// The frame budget's plan: the finest reduced resolution that fits, from measured costs,
// and the warp's share given to its rays.
#include <gtest/gtest.h>

#include "core/coarse_trace.h"
#include "interact_node/frame_budget.h"

namespace splitray {
namespace {

TEST(FrameBudget, TheFinestReducedResolutionThatFitsFromWhatWasMeasured) {
  FrameBudget b(1000.0 / 30.0);
  EXPECT_TRUE(b.on());
  EXPECT_FALSE(FrameBudget().on());
  EXPECT_NEAR(b.planned_ms(), kPlannedShare * 1000.0 / 30.0, 1e-9);
  // A trace of 100 000 pixels took 100 ms: 1 us a pixel.
  b.traced(100.0, 100000);
  EXPECT_NEAR(b.pixel_ns(), 1000.0, 1e-6);
  const int w = 1280, h = 720;  // 921 600 pixels: 922 ms at the full resolution
  EXPECT_EQ(b.coarse_scale(w, h, 1000.0), 1);
  EXPECT_EQ(b.coarse_scale(w, h, 250.0), 2);
  EXPECT_EQ(b.coarse_scale(w, h, 28.0), 8);
  EXPECT_EQ(b.coarse_scale(w, h, 0.0), kCoarseScales[std::size(kCoarseScales) - 1]);  // none fits: the coarsest
  EXPECT_LE(b.coarse_ms(w, h, 8), 28.0);
  // Tiles of 256 pixels at 1 us: 39 in 10 ms.
  EXPECT_EQ(b.tiles_that_fit(10.0), 39u);
  // A warp that traced 1000 holes in 2 ms and re-shaded 4000 pixels in 8 ms.
  WarpStats s;
  s.retraced = 1000;
  s.holes_ms = 2.0;
  s.reshaded = 3000;
  s.detail_traced = 1000;
  s.reshade_ms = 9.0;
  s.rays_ms = 8.0;  // the rest, 1 ms, is the re-shade's work besides its rays
  s.splat_ms = 3.0;
  s.resolve_ms = 2.0;
  b.warped(s, 230400);
  const WarpBudget wb = b.warp_budget(20.0);
  EXPECT_EQ(wb.ms, 20.0);
  EXPECT_NEAR(wb.hole_ns, 2000.0, 1e-6);
  EXPECT_NEAR(wb.reshade_ns, 2000.0, 1e-6);
  EXPECT_NEAR(b.warp_fixed_ms(230400), 6.0, 1e-6);
  // What presenting takes comes off the plan.
  b.set_other_ms(10.0);
  EXPECT_NEAR(b.planned_ms(), kPlannedShare * 1000.0 / 30.0 - 10.0, 1e-9);
}

// The warp-or-reduced-trace rule on frames measured in nav_bench (PSNR against the full
// trace): it takes whichever of the two measured nearer, or either where they were within
// a decibel.
TEST(FrameBudget, AWarpOrAReducedTraceWhicheverMeasuredNearer) {
  struct Case {
    const char* what;
    double left_share, distance_deg, block_deg;
    bool reduced;
  };
  const Case cases[] = {
      // The mirror scene at 1280x720, a reduced trace at 1/8 (blocks of 0.5 degrees, 29.7 dB).
      {"mirrors 720p, 1 degree (28 dB)", 0.5, 1.0, 0.5, true},
      {"mirrors 720p, a new source (32.6 dB)", 0.32, 0.22, 0.5, false},
      // At 640x360, 1/8 (blocks of 1 degree, 26.5 dB).
      {"mirrors 360p, 1.7 degrees (27.7 dB)", 0.54, 1.72, 1.0, false},
      {"mirrors 360p, 3 degrees (24-26 dB)", 0.5, 3.0, 1.0, true},
      {"mirrors 360p, re-shaded (28 dB)", 0.03, 1.17, 1.0, false},
      // The demo at 1280x720, 1/16 (blocks of 1 degree, 25.7 dB).
      {"demo 720p, 4.9 degrees (28.6 dB)", 0.24, 4.9, 1.0, false},
      {"demo 720p, 10 degrees (25.3 dB against 26.9)", 0.18, 10.2, 1.0, true},
  };
  for (const Case& c : cases)
    EXPECT_EQ(reduced_trace_is_nearer(c.left_share, c.distance_deg, c.block_deg), c.reduced) << c.what;
}

}  // namespace
}  // namespace splitray
