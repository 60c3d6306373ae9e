// The camera's rays against independent constructions: the pinhole against its textbook
// formula, an off-axis view against the screen point each pixel must look through.
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include <gtest/gtest.h>

#include "core/camera.h"
#include "core/culling.h"
#include "core/error.h"

namespace splitray {
namespace {

constexpr int kCameraW = 64, kCameraH = 40;

float distance(const glm::vec3& a, const glm::vec3& b) { return glm::length(a - b); }

TEST(Camera, PinholeRaysAreTheTextbookOnes) {
  const Camera c{.eye = {1, 2, 3}, .target = {-1, 0.5f, -2}, .up = {0, 1, 0}, .fov_deg = 50};
  const CameraRays rays(c, kCameraW, kCameraH);
  const glm::vec3 forward = glm::normalize(c.target - c.eye);
  const glm::vec3 right = glm::normalize(glm::cross(forward, c.up)), up = glm::cross(right, forward);
  const float ty = std::tan(glm::radians(c.fov_deg) / 2), tx = ty * kCameraW / kCameraH;
  for (int y = 0; y < kCameraH; y += 3)
    for (int x = 0; x < kCameraW; x += 3) {
      const float sx = (2.0f * (x + 0.5f) / kCameraW - 1.0f) * tx,
                  sy = (1.0f - 2.0f * (y + 0.5f) / kCameraH) * ty;
      const Ray r = rays.primary(x, y);
      EXPECT_EQ(r.org, c.eye);
      EXPECT_LT(distance(r.dir, glm::normalize(forward + sx * right + sy * up)), 1e-6f) << x << "," << y;
    }
  EXPECT_LT(distance(rays.forward(), forward), 1e-6f);
}

TEST(Camera, OffAxisRaysGoThroughTheScreen) {
  // A wall to the viewer's left, seen from a head near one of its edges.
  const Screen s{{-2, 0, 2}, {-2, 0, -1}, {-2, 2.5f, 2}};
  const Camera c{.eye = {0.3f, 1.7f, 1.6f}, .screen = s};
  const CameraRays rays(c, kCameraW, kCameraH);
  const glm::vec3 u = s.lower_right - s.lower_left, v = s.upper_left - s.lower_left;
  for (int y = 0; y < kCameraH; y += 3)
    for (int x = 0; x < kCameraW; x += 3) {
      const glm::vec3 want = s.lower_left + (x + 0.5f) / kCameraW * u + (1.0f - (y + 0.5f) / kCameraH) * v;
      const Ray r = rays.primary(x, y);
      const float t = (-2.0f - r.org.x) / r.dir.x;  // the wall is the plane x = -2
      ASSERT_GT(t, 0.0f);
      EXPECT_LT(distance(r.org + t * r.dir, want), 1e-5f) << x << "," << y;
      // project() is primary()'s inverse: a point along the ray lands on the pixel centre.
      const glm::vec3 p = rays.project(r.org + 3.7f * r.dir);
      EXPECT_NEAR(p.x, x + 0.5f, 1e-3f);
      EXPECT_NEAR(p.y, y + 0.5f, 1e-3f);
      EXPECT_NEAR(p.z, glm::dot(3.7f * r.dir, rays.forward()), 1e-4f);
    }
  // Depths are measured along the wall's normal, toward the wall.
  EXPECT_LT(distance(rays.forward(), {-1, 0, 0}), 1e-6f);
  EXPECT_LE(rays.project(c.eye + glm::vec3(1, 0, 0)).z, 0.0f);  // behind the viewer
}

TEST(Camera, ASymmetricScreenIsThePinhole) {
  const Camera pinhole{.eye = {0, 1, 4}, .target = {0, 1, 0}, .up = {0, 1, 0}, .fov_deg = 60};
  const float ty = std::tan(glm::radians(30.0f)), tx = ty * kCameraW / kCameraH;
  const Camera wall{.eye = {0, 1, 4}, .screen = Screen{{-tx, 1 - ty, 3}, {tx, 1 - ty, 3}, {-tx, 1 + ty, 3}}};
  const CameraRays a(pinhole, kCameraW, kCameraH), b(wall, kCameraW, kCameraH);
  for (int y = 0; y < kCameraH; y += 5)
    for (int x = 0; x < kCameraW; x += 5)
      EXPECT_LT(distance(a.primary(x, y).dir, b.primary(x, y).dir), 1e-6f);
}

// The warp's splat projects rows of points at once; it must land them where project()
// does, bit for bit, or a warped pixel could take another source pixel than it would.
TEST(Camera, ProjectingManyPointsGivesProjectsBits) {
  const Camera c{.eye = {1, 2, 3}, .target = {-1, 0.5f, -2}, .up = {0, 1, 0}, .fov_deg = 50};
  const CameraRays rays(c, kCameraW, kCameraH);
  std::vector<float> x, y, z;
  for (int i = 0; i < 1000; ++i) {
    // Points in front, beside, behind and in the eye's plane, some very far.
    const glm::vec3 p = c.eye + glm::vec3(std::sin(i * 0.37f), std::cos(i * 0.91f), std::sin(i * 1.3f)) *
                                    (i % 7 == 0 ? 1e5f : static_cast<float>(1 + i % 13));
    x.push_back(p.x), y.push_back(p.y), z.push_back(p.z);
  }
  x.push_back(c.eye.x), y.push_back(c.eye.y), z.push_back(c.eye.z);
  const std::size_t n = x.size();
  std::vector<float> px(n), py(n), pz(n);
  rays.project(x, y, z, px, py, pz);
  int behind = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const glm::vec3 want = rays.project({x[i], y[i], z[i]});
    behind += want.z <= 0.0f;
    EXPECT_EQ(std::bit_cast<std::uint32_t>(px[i]), std::bit_cast<std::uint32_t>(want.x)) << i;
    EXPECT_EQ(std::bit_cast<std::uint32_t>(py[i]), std::bit_cast<std::uint32_t>(want.y)) << i;
    EXPECT_EQ(std::bit_cast<std::uint32_t>(pz[i]), std::bit_cast<std::uint32_t>(want.z)) << i;
  }
  EXPECT_GT(behind, 100);
  EXPECT_THROW(rays.project(x, y, std::span<const float>(z).first(3), px, py, pz), Error);
}

TEST(Camera, RefusesScreensThatCannotBeViews) {
  auto problem = [](const Screen& s, glm::vec3 eye = {0, 0, 5}) { return camera_problem({.eye = eye, .screen = s}); };
  EXPECT_EQ(problem({{-1, -1, 0}, {1, -1, 0}, {-1, 1, 0}}), "");
  EXPECT_NE(problem({{-1, -1, 0}, {1, -1, 0}, {0, 1, 0}}).find("not a rectangle"), std::string::npos);
  EXPECT_NE(problem({{-1, -1, 0}, {-1, -1, 0}, {-1, 1, 0}}).find("no area"), std::string::npos);
  EXPECT_NE(problem({{-1, -1, 0}, {1, -1, 0}, {-1, 1, 0}}, {3, 3, 0}).find("plane"), std::string::npos);
  EXPECT_NE(problem({{NAN, -1, 0}, {1, -1, 0}, {-1, 1, 0}}).find("NaN"), std::string::npos);
  EXPECT_THROW(CameraRays(Camera{.eye = {0, 0, 0}, .screen = Screen{{-1, -1, 0}, {1, -1, 0}, {-1, 1, 0}}}, 4, 4), Error);
}

// O's rectangle on the screen: every pixel whose primary ray meets the box lies inside
// it (against the slab test, pixel by pixel), and it stays within the image.
TEST(Camera, ScreenRectHoldsEveryPixelThatSeesTheBox) {
  const Camera c{.eye = {0, 0, 5}, .target = {0, 0, 0}, .up = {0, 1, 0}, .fov_deg = 50};
  const CameraRays rays(c, kCameraW, kCameraH);
  for (const Bounds& box : {Bounds{{-0.5f, -0.3f, -0.2f}, {0.4f, 0.6f, 0.3f}},
                            Bounds{{1.5f, -2.0f, -1.0f}, {4.0f, -1.0f, 0.0f}}}) {  // the second runs off the image
    const PixelRect r = screen_rect(rays, box);
    EXPECT_GE(r.x0, 0);
    EXPECT_GE(r.y0, 0);
    EXPECT_LE(r.x1, kCameraW);
    EXPECT_LE(r.y1, kCameraH);
    EXPECT_FALSE(r.empty());
    EXPECT_LT(r.x1 - r.x0, kCameraW);
    int seen = 0;
    for (int y = 0; y < kCameraH; ++y)
      for (int x = 0; x < kCameraW; ++x) {
        const Ray ray = rays.primary(x, y);
        if (!ray_may_hit(ray.org, ray.dir, ray.tnear, std::numeric_limits<float>::infinity(), box)) continue;
        ++seen;
        EXPECT_TRUE(r.contains(x, y)) << x << "," << y;
      }
    EXPECT_GT(seen, 0);
  }
  // A box reaching behind the eye may cover any pixel; an empty one none.
  const PixelRect all = screen_rect(rays, Bounds{{-1, -1, 4}, {1, 1, 6}});
  EXPECT_EQ(all.x0, 0);
  EXPECT_EQ(all.y0, 0);
  EXPECT_EQ(all.x1, kCameraW);
  EXPECT_EQ(all.y1, kCameraH);
  EXPECT_TRUE(screen_rect(rays, Bounds{}).empty());
}

}  // namespace
}  // namespace splitray
