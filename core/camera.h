// Primary rays of a pinhole camera, one through each pixel's centre.
#pragma once

#include <glm/glm.hpp>

#include "query.h"
#include "scene_desc.h"

namespace splitray {

class CameraRays {
 public:
  CameraRays(const Camera& camera, int width, int height);

  Ray primary(int x, int y) const;
  // Pixel coordinates (x right, y down, continuous) and the view depth of a world point;
  // depth <= 0 means behind the camera.
  glm::vec3 project(const glm::vec3& world) const;

  int width() const { return width_; }
  int height() const { return height_; }

 private:
  int width_, height_;
  glm::vec3 eye_, forward_, right_, up_;
  float tan_half_y_, tan_half_x_;
};

}  // namespace splitray
