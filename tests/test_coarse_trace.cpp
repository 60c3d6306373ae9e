// A reduced-resolution trace refined tile by tile ends as the full trace, bit for bit.
#include <gtest/gtest.h>

#include "core/coarse_trace.h"
#include "core/scene_builders.h"
#include "core/warp.h"

namespace splitray {
namespace {

TEST(CoarseTrace, RefinedInTilesItIsTheFullTraceBitForBit) {
  Scene scene(demo_scene());
  const Tracer tracer(scene, 3);
  const int w = 100, h = 60;  // tiles clipped at the edges
  const Image want = tracer.render(scene.camera(), w, h);
  CoarseTrace coarse(tracer);
  coarse.start(scene.camera(), w, h, 4);
  EXPECT_FALSE(coarse.complete());
  EXPECT_GT(max_abs_diff(coarse.image(), want), 0.0f);
  const double first_db = psnr(coarse.image(), want);
  EXPECT_GT(first_db, 20.0);  // a picture, blurred, not garbage
  std::size_t left = coarse.tiles_left();
  EXPECT_EQ(left, coarse.tiles());
  while (!coarse.complete()) {
    const std::size_t now = coarse.refine(3);
    EXPECT_EQ(now, left >= 3 ? left - 3 : 0);
    left = now;
  }
  EXPECT_EQ(max_abs_diff(coarse.image(), want), 0.0f);
  // Scale 1 is the full trace at once.
  coarse.start(scene.camera(), w, h, 1);
  EXPECT_TRUE(coarse.complete());
  EXPECT_EQ(max_abs_diff(coarse.image(), want), 0.0f);
  EXPECT_THROW(coarse.start(scene.camera(), w, h, 3), Error);
}

TEST(CoarseTrace, TheCentreIsRefinedFirst) {
  Scene scene(demo_scene());
  const Tracer tracer(scene, 1);
  const int w = 176, h = 80;  // 11 x 5 tiles: one of them at the centre
  const Image want = tracer.render(scene.camera(), w, h);
  CoarseTrace coarse(tracer);
  coarse.start(scene.camera(), w, h, 8);
  coarse.refine(1);
  // The one tile traced is the one at the image's centre.
  for (int y = 32; y < 48; ++y)
    for (int x = 80; x < 96; ++x) EXPECT_EQ(coarse.image().at(x, y), want.at(x, y)) << x << "," << y;
}

}  // namespace
}  // namespace splitray
