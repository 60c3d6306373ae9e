// Rays and the single-ray Embree queries. Every path (full trace, precompute, update)
// asks Embree through these two functions, so the same ray gets the same answer.
#pragma once

#include <cstdint>
#include <limits>
#include <optional>
#include <span>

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

// A packet of neighbouring rays (a 4x2 block of primary rays) asked at once: Embree
// traverses them together, which costs about a third of asking them one by one here. The
// answers are intersect()'s ray by ray, except where Embree's two paths may choose
// otherwise: between two surfaces at the same distance, at a cut-out's edge, and where a
// ray passes exactly through the edge two triangles share (the single-ray test is not
// watertight there) (docs/shading.md, "Packets"). `hits[i]` answers `rays[i]`; at most
// kPacketSize rays.
inline constexpr int kPacketSize = 8;
void intersect_packet(RTCScene scene, std::span<const Ray> rays, std::span<std::optional<Hit>> hits);
// occluded() for a packet of rays (the shadow rays of a packet's hits towards one light):
// bit i of the answer set where rays[i] is blocked. At most kPacketSize rays; the same
// answers but at cracks and cut-outs' edges, as above.
std::uint32_t occluded_packet(RTCScene scene, std::span<const Ray> rays);

}  // namespace splitray
