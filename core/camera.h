// Primary rays of a camera, one through each pixel's centre: a pinhole looking at its
// target, or off-axis through a screen rectangle (a projection wall's view). Both are
// one construction: the image is a rectangle in the world seen from the eye.
#pragma once

#include <cstdint>
#include <span>
#include <string>

#include <glm/glm.hpp>

#include "core/query.h"
#include "core/scene_desc.h"

namespace splitray {

// The largest image side splitray renders, in pixels (each of width and height).
inline constexpr int kMaxImageSide = 16384;

// What makes `camera` unusable ("is NaN or infinite", "has a screen that is not a
// rectangle", ...), or empty. Scenes, the wire and CameraRays refuse by this one rule.
std::string camera_problem(const Camera& camera);

// A pinhole camera's axes, orthonormal, as its rays are built from them: forward towards
// the target, right = forward x up normalised, up = right x forward.
struct CameraAxes {
  glm::vec3 forward, right, up;
};
CameraAxes camera_axes(const Camera& camera);

// Sub-pixel sample k of every pixel (docs/shading.md, "Anti-aliasing"): the 2-D Sobol
// (0,2)-sequence shifted by one half, so sample 0 is the pixel centre and the first 4^m
// samples fall one in each cell of a 2^m x 2^m grid. The same k for every pixel.
glm::vec2 sample_offset(std::uint32_t k);

class CameraRays {
 public:
  // Throws splitray::Error if camera_problem() names a problem or the size is empty.
  CameraRays(const Camera& camera, int width, int height);

  Ray primary(int x, int y) const { return primary(x, y, {0.5f, 0.5f}); }
  // Through the point `sub` (in [0, 1)^2, from the pixel's upper left corner) of pixel (x, y).
  Ray primary(int x, int y, const glm::vec2& sub) const {
    Ray r;
    r.org = eye_;
    r.dir = glm::normalize(corner_ + (static_cast<float>(x) + sub.x) * du_ + (static_cast<float>(y) + sub.y) * dv_);
    r.cone_spread = pixel_spread_;
    return r;
  }
  // The direction (not unit length) from the eye through the continuous pixel point (x, y)
  // (x right, y down; a pixel's centre is at + 0.5): primary()'s before it is normalised.
  glm::vec3 through(float x, float y) const { return corner_ + x * du_ + y * dv_; }
  const glm::vec3& eye() const { return eye_; }
  // A pixel's width over its distance, at the image's centre (a primary ray's cone_spread).
  float pixel_spread() const { return pixel_spread_; }
  // Pixel coordinates (x right, y down, continuous) and the view depth (along forward())
  // of a world point; depth <= 0 means behind the camera.
  glm::vec3 project(const glm::vec3& world) const {
    const glm::vec3 d = world - eye_;
    const float z = glm::dot(d, forward_);
    if (z <= 0.0f) return {0.0f, 0.0f, z};
    const float inv = 1.0f / z;
    return {glm::dot(d, to_x_) * inv - offset_x_, glm::dot(d, to_y_) * inv - offset_y_, z};
  }
  // project() of many points given as coordinate arrays (structure of arrays, so that the
  // loop runs in SIMD lanes): the same arithmetic in the same order, the same bits. Pixel
  // coordinates into `px`, `py` and depths into `pz`, each as long as `x`.
  void project(std::span<const float> x, std::span<const float> y, std::span<const float> z,
               std::span<float> px, std::span<float> py, std::span<float> pz) const;
  // The unit normal of the image plane, away from the eye: depths are measured along it.
  const glm::vec3& forward() const { return forward_; }

  int width() const { return width_; }
  int height() const { return height_; }

 private:
  int width_, height_;
  glm::vec3 eye_;
  glm::vec3 corner_;  // from the eye to the image's upper left corner
  glm::vec3 du_, dv_; // one pixel right, one pixel down, in the image plane
  glm::vec3 forward_;
  glm::vec3 to_x_, to_y_;  // project(): pixel coordinates are dot(d, to) / depth - offset
  float offset_x_, offset_y_;
  float pixel_spread_;  // a pixel's width over its distance, at the image's centre
};

// A rectangle of pixels, [x0, x1) x [y0, y1); empty where x0 >= x1 or y0 >= y1.
struct PixelRect {
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;

  bool empty() const { return x0 >= x1 || y0 >= y1; }
  bool contains(int x, int y) const { return x >= x0 && x < x1 && y >= y0 && y < y1; }
  // Whether the two share a pixel.
  bool meets(const PixelRect& o) const {
    return !empty() && !o.empty() && x0 < o.x1 && o.x0 < x1 && y0 < o.y1 && o.y0 < y1;
  }
};

// The pixels of `rays`' image whose primary rays may meet `box` (O's rectangle on the
// screen, for the split update, the warp and the window's highlight): the box's eight
// corners projected, one pixel more on every side, clipped to the image; the whole image
// where the box reaches behind the eye; nothing for an empty box.
PixelRect screen_rect(const CameraRays& rays, const Bounds& box);

}  // namespace splitray
