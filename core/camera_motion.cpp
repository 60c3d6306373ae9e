#include "core/camera_motion.h"

#include <algorithm>
#include <cmath>

#include <glm/gtc/quaternion.hpp>

#include "core/camera.h"

namespace splitray {

namespace {

// Below this turn (radians) between the two frames, the motion is a plain translation.
constexpr double kStillTurn = 1e-9;

glm::dvec3 d(const glm::vec3& v) { return glm::dvec3(v); }

}  // namespace

Camera camera_along(const Camera& a, const Camera& b, double f) {
  if (f == 0.0 || a == b) return a;
  if (f == 1.0) return b;
  Camera out = f < 1.0 ? a : b;
  if (a.screen || b.screen) {
    out.eye = glm::vec3(d(a.eye) + f * (d(b.eye) - d(a.eye)));
    return out;
  }
  const CameraAxes fa = camera_axes(a), fb = camera_axes(b);
  // Columns right, up, -forward: a right-handed frame.
  const glm::dmat3 ma(d(fa.right), d(fa.up), -d(fa.forward)), mb(d(fb.right), d(fb.up), -d(fb.forward));
  const glm::dquat q = glm::normalize(glm::quat_cast(mb * glm::transpose(ma)));  // a's frame to b's
  const double angle = glm::angle(q);
  const glm::dvec3 ea = d(a.eye), eb = d(b.eye);
  glm::dvec3 eye;
  glm::dquat qf(1.0, 0.0, 0.0, 0.0);
  if (!(angle > kStillTurn)) {
    eye = ea + f * (eb - ea);
  } else {
    // eb = q (ea - c) + c + slide * axis for a point c on the screw's axis: the part of
    // eb - q ea along the axis is the slide; across it, c solves (I - q) c = that part,
    // and on the plane across the axis (I - R(angle))^-1 v = v / 2 + cot(angle / 2) (axis x v) / 2.
    const glm::dvec3 axis = glm::axis(q);
    const glm::dvec3 delta = eb - q * ea;
    const double slide = glm::dot(delta, axis);
    const glm::dvec3 across = delta - slide * axis;
    const glm::dvec3 c = 0.5 * across + 0.5 / std::tan(0.5 * angle) * glm::cross(axis, across);
    qf = glm::angleAxis(f * angle, axis);
    eye = qf * (ea - c) + c + f * slide * axis;
  }
  const glm::dmat3 m = glm::mat3_cast(qf) * ma;
  const double da = glm::length(d(a.target) - ea), db = glm::length(d(b.target) - eb);
  const double distance = std::max(da + f * (db - da), 1e-3 * std::max(da, db));
  out.eye = glm::vec3(eye);
  out.target = glm::vec3(eye - distance * m[2]);
  out.up = glm::vec3(m[1]);
  out.fov_deg = static_cast<float>(std::clamp(static_cast<double>(a.fov_deg) + f * (b.fov_deg - a.fov_deg), 1.0, 179.0));
  return out;
}

Camera camera_at(const Camera& a, double ta, const Camera& b, double tb, double t) {
  if (!(tb > ta)) return b;
  return camera_along(a, b, (t - ta) / (tb - ta));
}

}  // namespace splitray
