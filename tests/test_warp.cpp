// Depth-image warping approximates, so its error is measured against the full trace.
#include <glm/gtc/matrix_transform.hpp>
#include <gtest/gtest.h>

#include "core/precompute.h"
#include "core/scene_builders.h"
#include "core/split_update.h"
#include "core/warp.h"

namespace splitray {
namespace {

constexpr int kWarpW = 160, kWarpH = 90;

Camera turned(const Camera& c, float deg) {
  Camera out = c;
  const glm::mat4 r = glm::rotate(glm::mat4(1.0f), glm::radians(deg), c.up);
  out.target = c.eye + glm::vec3(r * glm::vec4(c.target - c.eye, 0.0f));
  return out;
}

struct WarpFixture {
  Scene scene{demo_scene()};
  std::shared_ptr<GBuffer> g =
      precompute(scene, scene.camera(), kWarpW, kWarpH, 1, scene.desc().resolve("door"));
  SplitFrame frame{scene, g};
  WarpFixture() { frame.update(); }
};

TEST(Warp, TheSameCameraGivesTheSourceBack) {
  WarpFixture f;
  Warper warper(f.scene, 1, kWarpW * kWarpH);
  Image out;
  const WarpStats st = warper.warp(*f.g, f.frame.image(), f.frame.classes(), f.frame.o_set(), f.scene.camera(), out);
  // Every pixel lands on itself; O's own pixels are traced again, exactly.
  EXPECT_LE(max_abs_diff(out, f.frame.image()), 1e-4f);
  EXPECT_EQ(st.filled, 0u);
  EXPECT_GT(st.warped, static_cast<std::uint64_t>(kWarpW * kWarpH * 0.95));
}

TEST(Warp, ErrorGrowsWithTheTurnAndStaysBounded) {
  WarpFixture f;
  Warper warper(f.scene, 1, kWarpW * kWarpH);  // every hole traced
  const Tracer full(f.scene, 1);
  double last = std::numeric_limits<double>::infinity();
  for (auto [deg, at_least] : {std::pair{1.0f, 30.0}, std::pair{5.0f, 25.0}}) {
    const Camera c = turned(f.scene.camera(), deg);
    Image out;
    const WarpStats st = warper.warp(*f.g, f.frame.image(), f.frame.classes(), f.frame.o_set(), c, out);
    const double db = psnr(out, full.render(c, kWarpW, kWarpH));
    SCOPED_TRACE(deg);
    EXPECT_GT(st.holes, 0u);  // the new strip at the screen's edge at least
    EXPECT_EQ(st.retraced, st.holes);
    EXPECT_GT(db, at_least);  // view-dependent shading on warped pixels is the error
    EXPECT_LE(db, last);
    last = db;
  }
}

TEST(Warp, BudgetLimitsTheRetraceAndFillsTheRest) {
  WarpFixture f;
  Warper warper(f.scene, 1, 20, {.refuse = false});  // the rule would refuse this much fill
  Image out;
  const WarpStats st =
      warper.warp(*f.g, f.frame.image(), f.frame.classes(), f.frame.o_set(), turned(f.scene.camera(), 5.0f), out);
  EXPECT_EQ(st.retraced, 20u);
  EXPECT_EQ(st.hole_scale, kHoleScales[std::size(kHoleScales) - 1]);  // the coarsest, spread
  EXPECT_EQ(st.upsampled + st.filled, st.holes - 20u);
  EXPECT_GT(st.filled, 0u);
  for (const auto& p : out.pixels()) ASSERT_TRUE(std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z));
}

TEST(Warp, OIsTracedAtTheNewCamera) {
  WarpFixture f;
  const auto door = f.scene.desc().resolve("door");
  for (ObjectId id : door) f.scene.set_transform(id, glm::translate(glm::mat4(1.0f), {0.0f, 0.4f, 0.3f}) * f.scene.transform(id));
  f.frame.update();
  Warper warper(f.scene, 1, kWarpW * kWarpH);
  Image out;
  const Camera c = turned(f.scene.camera(), 1.0f);
  const WarpStats st = warper.warp(*f.g, f.frame.image(), f.frame.classes(), f.frame.o_set(), c, out);
  EXPECT_GT(st.o_pixels, 0u);
  // O's pixels are exact: compare them with the full trace where O is in front.
  const Image want = Tracer(f.scene, 1).render(c, kWarpW, kWarpH);
  const CameraRays rays(c, kWarpW, kWarpH);
  int checked = 0;
  for (int y = 0; y < kWarpH; ++y)
    for (int x = 0; x < kWarpW; ++x) {
      const auto hit = intersect(f.scene.all().handle(), rays.primary(x, y));
      if (!hit || std::find(door.begin(), door.end(), hit->object) == door.end()) continue;
      ++checked;
      EXPECT_LE(glm::length(out.at(x, y) - want.at(x, y)), 1e-3f) << x << "," << y;
    }
  EXPECT_GT(checked, 20);
}

// A pure turn (the eye in place) moves no reflection or highlight across its surface: the
// re-shade for the view does nothing, and only what resampling cannot reconstruct (edges,
// fine detail) is traced again. Moving the eye re-shades the pixels whose reflections
// move, fewer than every view-dependent pixel (the rule before the prediction).
TEST(Warp, APureTurnReshadesNothingAndAMoveReshadesWhatChanged) {
  WarpFixture f;
  Warper warper(f.scene, 1, kWarpW * kWarpH * 3 / 100);  // the default budget
  Warper every(f.scene, 1, kWarpW * kWarpH * 3 / 100, {.reshade_all = true});
  const Tracer full(f.scene, 1);
  const Camera c0 = f.scene.camera();
  for (float deg : {0.5f, 1.0f, 2.0f}) {
    const Camera c = turned(c0, deg);
    Image out;
    const WarpStats st = warper.warp(*f.g, f.frame.image(), f.frame.classes(), f.frame.o_set(), c, out);
    SCOPED_TRACE(deg);
    ASSERT_EQ(st.refused, nullptr);
    EXPECT_EQ(st.reshade_candidates, 0u);
    EXPECT_EQ(st.reshaded, 0u);
    EXPECT_GT(st.detail_traced, 0u);  // the silhouettes, at least
    EXPECT_GE(psnr(out, full.render(c, kWarpW, kWarpH)), 30.0);
  }
  Camera moved = c0;
  const glm::vec3 side = 0.01f * scene_size(f.scene) * glm::normalize(glm::cross(c0.target - c0.eye, c0.up));
  moved.eye += side, moved.target += side;
  Image out, all_out;
  const WarpStats st = warper.warp(*f.g, f.frame.image(), f.frame.classes(), f.frame.o_set(), moved, out);
  const WarpStats all = every.warp(*f.g, f.frame.image(), f.frame.classes(), f.frame.o_set(), moved, all_out);
  ASSERT_EQ(st.refused, nullptr);
  EXPECT_GT(st.reshaded, 0u);  // the mirror's and the glass ball's reflections moved
  EXPECT_LT(st.reshaded, all.reshaded);
  const Image want = full.render(moved, kWarpW, kWarpH);
  EXPECT_GE(psnr(out, want), 30.0);
  EXPECT_GE(psnr(out, want), psnr(all_out, want) - 1.0);  // as good, give or take, for less
}

TEST(Warp, JumpsAreRefusedWithTheReason) {
  WarpFixture f;
  Warper warper(f.scene, 1, kWarpW * kWarpH * 3 / 100);
  Image out;
  const Camera c0 = f.scene.camera();
  auto refused = [&](const Camera& c) {
    const WarpStats st = warper.warp(*f.g, f.frame.image(), f.frame.classes(), f.frame.o_set(), c, out);
    return std::string(st.refused ? st.refused : "");
  };
  EXPECT_EQ(refused(turned(c0, 30.0f)), "camera turned too far");
  Camera zoom = c0;
  zoom.fov_deg += 5.0f;
  EXPECT_EQ(refused(zoom), "field of view changed");
  Camera moved = c0;
  moved.eye += glm::vec3(0.25f * scene_size(f.scene), 0.0f, 0.0f);
  moved.target += glm::vec3(0.25f * scene_size(f.scene), 0.0f, 0.0f);
  EXPECT_EQ(refused(moved), "camera moved too far");
  // Within the rule's angle but the budget cannot trace the holes even coarsely: refused.
  Warper tight(f.scene, 1, 10);
  EXPECT_STREQ(tight.warp(*f.g, f.frame.image(), f.frame.classes(), f.frame.o_set(), turned(c0, 10.0f), out).refused,
               "holes beyond the budget");
}

TEST(Warp, HolesBeyondTheBudgetAreTracedAtAReducedResolution) {
  WarpFixture f;
  Warper warper(f.scene, 1, kWarpW * kWarpH * 3 / 100);
  Image out;
  const Camera c = turned(f.scene.camera(), 5.0f);
  const WarpStats st = warper.warp(*f.g, f.frame.image(), f.frame.classes(), f.frame.o_set(), c, out);
  ASSERT_EQ(st.refused, nullptr);
  EXPECT_GT(st.hole_scale, 1);
  EXPECT_LE(st.retraced, warper.budget());
  EXPECT_EQ(st.retraced + st.upsampled + st.filled, st.holes);
  EXPECT_GE(psnr(out, Tracer(f.scene, 1).render(c, kWarpW, kWarpH)), 30.0);
}

// Every warped pixel shows the nearest source sample that lands in it (the lowest source
// pixel of equal depth), however the splat spreads its z-tests over threads: a small turn
// lands each band of rows near itself, a roll and a sideways move far from it. A source
// image that is its own pixel numbers names the sample each pixel took.
TEST(Warp, EachPixelShowsTheNearestSampleThatLandsInIt) {
  constexpr int w = 320, h = 180;
  Scene scene{demo_scene()};
  const Camera c0 = scene.camera();
  const std::shared_ptr<GBuffer> g = precompute(scene, c0, w, h, 1, {});
  Image numbers(w, h);
  for (int p = 0; p < w * h; ++p) numbers.pixels()[p] = glm::vec3(static_cast<float>(p), 0.0f, 0.0f);
  Camera rolled = c0;
  rolled.up = glm::vec3(glm::rotate(glm::mat4(1.0f), glm::radians(25.0f), c0.target - c0.eye) *
                        glm::vec4(c0.up, 0.0f));
  Camera moved = c0;
  const glm::vec3 side = 0.05f * scene_size(scene) * glm::normalize(glm::cross(c0.target - c0.eye, c0.up));
  moved.eye += side, moved.target += side;
  const InstanceSet& none = scene.make_set({});
  // The splat alone: colours neither resampled nor traced again.
  Warper warper(scene, 1, 0, {.reshade = false, .resample = false, .detail = false, .refuse = false, .coarse_holes = false});
  const CameraRays from(c0, w, h);
  for (const Camera& c : {turned(c0, 1.0f), rolled, moved, turned(c0, 40.0f)}) {
    // The z-test, one sample after another, of the samples at a finite distance.
    const CameraRays to(c, w, h);
    std::vector<std::pair<float, int>> nearest(static_cast<std::size_t>(w) * h, {0.0f, -1});
    for (int p = 0; p < w * h; ++p) {
      if (!std::isfinite(g->primary_t[p])) continue;
      const Ray ray = from.primary(p % w, p / w);
      const glm::vec3 s = to.project(ray.org + g->primary_t[p] * ray.dir);
      if (!(s.z > 0.0f && s.x >= 0.0f && s.x < w && s.y >= 0.0f && s.y < h)) continue;
      auto& [depth, source] = nearest[static_cast<std::size_t>(s.y) * w + static_cast<std::size_t>(s.x)];
      if (source < 0 || s.z < depth) depth = s.z, source = p;
    }
    Image out;
    const WarpStats st = warper.warp(*g, numbers, {}, none, c, out);
    std::uint64_t covered = 0, wrong = 0;
    for (std::size_t q = 0; q < nearest.size(); ++q) {
      if (nearest[q].second < 0) continue;  // none, or only samples of rays that left the scene
      ++covered;
      wrong += out.pixels()[q] != glm::vec3(static_cast<float>(nearest[q].second), 0.0f, 0.0f);
    }
    EXPECT_GT(covered, static_cast<std::uint64_t>(w * h / 10));
    EXPECT_GE(st.warped, covered);
    EXPECT_EQ(wrong, 0u) << "of " << covered;
  }
  scene.release_set(none);
}

}  // namespace
}  // namespace splitray
