// The screw motion of a camera: exact at its ends, on the orbit's circle between them and
// past them, and a turn in place stays in place.
#include <gtest/gtest.h>

#include <glm/gtc/matrix_transform.hpp>

#include "core/camera.h"
#include "core/camera_motion.h"

namespace splitray {
namespace {

Camera orbit_camera(float deg) {
  Camera c;
  c.target = {1.0f, 0.5f, -2.0f};
  const glm::mat4 r = glm::rotate(glm::mat4(1.0f), glm::radians(deg), glm::vec3(0, 1, 0));
  c.eye = c.target + glm::vec3(r * glm::vec4(0.0f, 1.5f, 6.0f, 0.0f));
  return c;
}

void expect_same_view(const Camera& a, const Camera& b, float tolerance) {
  EXPECT_LE(glm::length(a.eye - b.eye), tolerance);
  const CameraAxes x = camera_axes(a), y = camera_axes(b);
  EXPECT_LE(glm::length(x.forward - y.forward), tolerance);
  EXPECT_LE(glm::length(x.up - y.up), tolerance);
  EXPECT_NEAR(a.fov_deg, b.fov_deg, tolerance);
}

TEST(CameraMotion, TheEndsAreTheCamerasGiven) {
  const Camera a = orbit_camera(0.0f), b = orbit_camera(10.0f);
  EXPECT_EQ(camera_along(a, b, 0.0), a);
  EXPECT_EQ(camera_along(a, b, 1.0), b);
  // Just before the end, the screw motion itself arrives at b.
  expect_same_view(camera_along(a, b, 1.0 - 1e-9), b, 1e-4f);
}

TEST(CameraMotion, AnOrbitStaysOnItsCircleBetweenAndBeyond) {
  const Camera a = orbit_camera(0.0f), b = orbit_camera(8.0f);
  for (double f : {0.25, 0.5, 0.75, 2.0, 3.5, -1.0})
    expect_same_view(camera_along(a, b, f), orbit_camera(static_cast<float>(8.0 * f)), 2e-4f);
  // A linear blend of the eyes would cut the circle's chord: 8 degrees at 6 units is
  // 0.015 inside halfway. The screw stays within float noise of it.
  const Camera half = camera_along(a, b, 0.5);
  EXPECT_NEAR(glm::length(half.eye - a.target), glm::length(a.eye - a.target), 1e-4f);
}

TEST(CameraMotion, ATurnInPlaceKeepsTheEyeAndADollyItsLine) {
  Camera a = orbit_camera(0.0f), turned = a;
  const glm::mat4 r = glm::rotate(glm::mat4(1.0f), glm::radians(12.0f), glm::vec3(0, 1, 0));
  turned.target = a.eye + glm::vec3(r * glm::vec4(a.target - a.eye, 0.0f));
  const Camera ahead = camera_along(a, turned, 3.0);
  EXPECT_LE(glm::length(ahead.eye - a.eye), 1e-4f);
  const glm::mat4 r3 = glm::rotate(glm::mat4(1.0f), glm::radians(36.0f), glm::vec3(0, 1, 0));
  EXPECT_LE(glm::length(camera_axes(ahead).forward - glm::normalize(glm::vec3(r3 * glm::vec4(a.target - a.eye, 0.0f)))),
            1e-4f);

  Camera dolly = a;
  const glm::vec3 step = 0.2f * glm::normalize(a.target - a.eye);
  dolly.eye += step;
  dolly.target += step;
  dolly.fov_deg = 50.0f;
  const Camera c = camera_at(a, 100.0, dolly, 150.0, 250.0);  // three steps on
  EXPECT_LE(glm::length(c.eye - (a.eye + 3.0f * step)), 1e-4f);
  EXPECT_NEAR(c.fov_deg, 60.0f, 1e-3f);
}

TEST(CameraMotion, OffAxisCamerasMoveTheirEyeOnly) {
  Camera a;
  a.screen = Screen{};
  Camera b = a;
  b.eye += glm::vec3(0.2f, 0.0f, 0.0f);
  const Camera c = camera_along(a, b, 0.5);
  EXPECT_EQ(c.screen, a.screen);
  EXPECT_LE(glm::length(c.eye - (a.eye + glm::vec3(0.1f, 0.0f, 0.0f))), 1e-6f);
}

}  // namespace
}  // namespace splitray
