// Rays and the single-ray Embree queries. Every path (full trace, precompute, update)
// asks Embree through these two functions, so the same ray gets the same answer.
#pragma once

#include <cstdint>
#include <limits>
#include <optional>

#include <glm/glm.hpp>

#include "core/scene_desc.h"

typedef struct RTCSceneTy* RTCScene;

namespace splitray {

struct Ray {
  glm::vec3 org{0.0f};
  glm::vec3 dir{0, 0, -1};
  float tnear = 0.0f;
  float tfar = std::numeric_limits<float>::infinity();
  // The ray's footprint as a cone (for texture filtering; Embree does not see it): its
  // width at the origin and how much it widens a unit of distance.
  float cone_width = 0.0f, cone_spread = 0.0f;
};

// The closest hit of a ray: distance, object (the instance id), triangle and barycentrics.
struct Hit {
  float t = 0.0f;
  ObjectId object = 0;
  std::uint32_t prim = 0;
  float u = 0.0f, v = 0.0f;
};

std::optional<Hit> intersect(RTCScene scene, const Ray& ray);
bool occluded(RTCScene scene, const Ray& ray);

}  // namespace splitray
