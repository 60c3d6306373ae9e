#include "core/camera.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>

#include "core/error.h"

namespace splitray {

glm::vec2 sample_offset(std::uint32_t k) {
  // x: the van der Corput sequence (k's bits reversed); y: Sobol's second dimension.
  std::uint32_t x = 0, y = 0;
  std::uint32_t v = 1u << 31;
  for (int bit = 0; bit < 32; ++bit, v ^= v >> 1)
    if ((k >> bit) & 1u) {
      x |= 1u << (31 - bit);
      y ^= v;
    }
  // The shift by one half (xor of the leading bit) keeps the net property; 24 bits are
  // exact in a float below 1.
  auto unit = [](std::uint32_t bits) { return static_cast<float>((bits ^ (1u << 31)) >> 8) * 0x1p-24f; };
  return {unit(x), unit(y)};
}


CameraAxes camera_axes(const Camera& c) {
  CameraAxes a;
  a.forward = glm::normalize(c.target - c.eye);
  a.right = glm::normalize(glm::cross(a.forward, c.up));
  a.up = glm::cross(a.right, a.forward);
  return a;
}

namespace {

bool finite(const glm::vec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }

// What CameraRays::project takes from the camera, in scalars.
struct Projection {
  float ex, ey, ez;  // the eye
  float fx, fy, fz;  // forward
  float ax, ay, az;  // to_x
  float bx, by, bz;  // to_y
  float offset_x, offset_y;
};

// CameraRays::project of many points. Its own function: GCC honours __restrict (that the
// arrays do not overlap, so the loop runs in SIMD lanes) on parameters only.
void project_points(const Projection& k, const float* __restrict xs, const float* __restrict ys,
                    const float* __restrict zs, std::size_t n, float* __restrict ox, float* __restrict oy,
                    float* __restrict oz) {
  const Projection c = k;
  // Every lane computes all of it (no early return behind the eye) and selects at the end;
  // glm::dot sums (x + y) + z, as here.
  for (std::size_t i = 0; i < n; ++i) {
    const float dx = xs[i] - c.ex, dy = ys[i] - c.ey, dz = zs[i] - c.ez;
    const float depth = dx * c.fx + dy * c.fy + dz * c.fz;
    const float inv = 1.0f / depth;
    const float sx = (dx * c.ax + dy * c.ay + dz * c.az) * inv - c.offset_x;
    const float sy = (dx * c.bx + dy * c.by + dz * c.bz) * inv - c.offset_y;
    // 0 behind the eye, by a bit mask: a branch would keep the division from SIMD lanes.
    const std::uint32_t keep = depth <= 0.0f ? 0u : ~0u;
    ox[i] = std::bit_cast<float>(std::bit_cast<std::uint32_t>(sx) & keep);
    oy[i] = std::bit_cast<float>(std::bit_cast<std::uint32_t>(sy) & keep);
    oz[i] = depth;
  }
}

}  // namespace

std::string camera_problem(const Camera& c) {
  if (!finite(c.eye) || !finite(c.target) || !finite(c.up) || !std::isfinite(c.fov_deg)) return "is NaN or infinite";
  if (c.screen) {
    const Screen& s = *c.screen;
    if (!finite(s.lower_left) || !finite(s.lower_right) || !finite(s.upper_left)) return "has a NaN or infinite screen";
    const glm::vec3 u = s.lower_right - s.lower_left, v = s.upper_left - s.lower_left;
    const float lu = glm::length(u), lv = glm::length(v);
    if (!(lu > 1e-6f && lv > 1e-6f)) return "has a screen of no area";
    // Corners measured in a room are not perfectly square: allow about 0.5 degrees.
    if (std::abs(glm::dot(u, v)) > 0.01f * lu * lv) return "has a screen that is not a rectangle";
    const glm::vec3 n = glm::cross(u, v) / (lu * lv);
    if (!(std::abs(glm::dot(c.eye - s.lower_left, n)) > 1e-6f * std::max(lu, lv)))
      return "has its eye in its screen's plane";
    return {};
  }
  if (!(c.fov_deg > 0.0f && c.fov_deg < 180.0f)) return "has a field of view outside (0, 180) degrees";
  if (c.eye == c.target) return "has its eye at its target";
  const glm::vec3 forward = glm::normalize(c.target - c.eye);
  const glm::vec3 right = glm::cross(forward, c.up);
  if (!finite(forward) || !(glm::dot(right, right) >= 1e-12f)) return "has its up vector parallel to its view";
  return {};
}

CameraRays::CameraRays(const Camera& c, int width, int height) : width_(width), height_(height), eye_(c.eye) {
  if (width <= 0 || height <= 0) throw Error("image size must be positive");
  if (const std::string problem = camera_problem(c); !problem.empty()) throw Error("camera " + problem);
  const float w = static_cast<float>(width), h = static_cast<float>(height);
  glm::vec3 lower_left, across, upward;  // the image rectangle: its corner and its sides
  if (c.screen) {
    lower_left = c.screen->lower_left;
    across = c.screen->lower_right - c.screen->lower_left;
    upward = c.screen->upper_left - c.screen->lower_left;
  } else {
    // The pinhole's image is the rectangle one unit in front of the eye.
    const auto [forward, right, up] = camera_axes(c);
    const float tan_y = std::tan(glm::radians(c.fov_deg) * 0.5f), tan_x = tan_y * w / h;
    lower_left = c.eye + forward - tan_x * right - tan_y * up;
    across = 2.0f * tan_x * right;
    upward = 2.0f * tan_y * up;
  }
  corner_ = lower_left + upward - eye_;
  du_ = across / w;
  dv_ = -upward / h;
  pixel_spread_ = glm::length(du_) / glm::length(lower_left + 0.5f * (across + upward) - eye_);
  forward_ = glm::normalize(glm::cross(upward, across));  // the plane's normal, turned away from the eye
  if (glm::dot(forward_, corner_) < 0.0f) forward_ = -forward_;
  // project(): the point eye + d meets the plane at eye + d * distance / depth; its pixel
  // coordinates there are its offsets from the corner along du and dv, per pixel.
  const float distance = glm::dot(corner_, forward_);
  to_x_ = du_ * (distance / glm::dot(du_, du_));
  to_y_ = dv_ * (distance / glm::dot(dv_, dv_));
  offset_x_ = glm::dot(corner_, du_) / glm::dot(du_, du_);
  offset_y_ = glm::dot(corner_, dv_) / glm::dot(dv_, dv_);
}

void CameraRays::project(std::span<const float> x, std::span<const float> y, std::span<const float> z,
                         std::span<float> px, std::span<float> py, std::span<float> pz) const {
  const std::size_t n = x.size();
  if (y.size() != n || z.size() != n || px.size() != n || py.size() != n || pz.size() != n)
    throw Error("project: coordinate arrays of different lengths");
  const Projection k{eye_.x,  eye_.y,  eye_.z,  forward_.x, forward_.y, forward_.z, to_x_.x,
                     to_x_.y, to_x_.z, to_y_.x, to_y_.y,    to_y_.z,    offset_x_,  offset_y_};
  project_points(k, x.data(), y.data(), z.data(), n, px.data(), py.data(), pz.data());
}

PixelRect screen_rect(const CameraRays& rays, const Bounds& box) {
  if (box.empty()) return {};
  const int w = rays.width(), h = rays.height();
  constexpr float kInf = std::numeric_limits<float>::infinity();
  float lo_x = kInf, lo_y = kInf, hi_x = -kInf, hi_y = -kInf;
  for (int i = 0; i < 8; ++i) {
    const glm::vec3 s = rays.project({(i & 1) ? box.hi.x : box.lo.x, (i & 2) ? box.hi.y : box.lo.y,
                                      (i & 4) ? box.hi.z : box.lo.z});
    if (s.z <= 0.0f) return {0, 0, w, h};
    lo_x = std::min(lo_x, s.x), hi_x = std::max(hi_x, s.x), lo_y = std::min(lo_y, s.y), hi_y = std::max(hi_y, s.y);
  }
  return {std::max(0, static_cast<int>(std::floor(lo_x)) - 1), std::max(0, static_cast<int>(std::floor(lo_y)) - 1),
          std::min(w, static_cast<int>(std::ceil(hi_x)) + 2), std::min(h, static_cast<int>(std::ceil(hi_y)) + 2)};
}

}  // namespace splitray
