#include "camera.h"

#include <cmath>

#include "error.h"

namespace splitray {

CameraRays::CameraRays(const Camera& c, int width, int height) : width_(width), height_(height), eye_(c.eye) {
  if (width <= 0 || height <= 0) throw Error("image size must be positive");
  forward_ = glm::normalize(c.target - c.eye);
  right_ = glm::cross(forward_, c.up);
  if (glm::dot(right_, right_) < 1e-12f) throw Error("camera up vector is parallel to the view direction");
  right_ = glm::normalize(right_);
  up_ = glm::cross(right_, forward_);
  tan_half_y_ = std::tan(glm::radians(c.fov_deg) * 0.5f);
  tan_half_x_ = tan_half_y_ * static_cast<float>(width) / static_cast<float>(height);
}

Ray CameraRays::primary(int x, int y) const {
  float sx = (2.0f * (static_cast<float>(x) + 0.5f) / static_cast<float>(width_) - 1.0f) * tan_half_x_;
  float sy = (1.0f - 2.0f * (static_cast<float>(y) + 0.5f) / static_cast<float>(height_)) * tan_half_y_;
  Ray r;
  r.org = eye_;
  r.dir = glm::normalize(forward_ + sx * right_ + sy * up_);
  return r;
}

glm::vec3 CameraRays::project(const glm::vec3& world) const {
  glm::vec3 d = world - eye_;
  float z = glm::dot(d, forward_);
  if (z <= 0.0f) return {0.0f, 0.0f, z};
  float sx = glm::dot(d, right_) / (z * tan_half_x_);
  float sy = glm::dot(d, up_) / (z * tan_half_y_);
  return {(sx + 1.0f) * 0.5f * static_cast<float>(width_), (1.0f - sy) * 0.5f * static_cast<float>(height_), z};
}

}  // namespace splitray
