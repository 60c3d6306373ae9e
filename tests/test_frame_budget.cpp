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

}  // namespace
}  // namespace splitray
