// The one shading function of splitray (docs/shading.md). The full tracer and the
// interaction path both call shade_local() at a hit and combine() to sum a node of the
// ray tree, in the same order, so that their images can be compared exactly.
#pragma once

#include <array>
#include <cstdint>
#include <optional>

#include <glm/glm.hpp>

#include "core/query.h"
#include "core/scene.h"

namespace splitray {

using LightMask = std::uint32_t;  // bit l set: light l reaches the point
static_assert(kMaxLights <= 32);

// Ray depth D: primary rays are depth 0; hits at depth < D spawn reflected and refracted
// rays; every hit casts its shadow rays. D = 1 is the paper's first order. The full trace
// and the split path serve the same depths.
inline constexpr int kMaxDepth = 16;

// The child rays a hit spawns, as a mask (the G-buffer stores it per node).
inline constexpr std::uint8_t kReflectedChild = 1, kRefractedChild = 2;

// A hit made ready for shading, in world space, normals facing the incoming ray.
struct SurfaceHit {
  glm::vec3 position;
  glm::vec3 normal;       // shading normal (interpolated where the mesh has normals)
  glm::vec3 geom_normal;  // geometric normal
  bool entering = true;   // the ray hit the side its geometric normal faces
  ObjectId object = 0;
  MaterialId material = 0;
  glm::vec2 uv[2]{};        // texture coordinates of each set (0 where the mesh has none)
  glm::vec3 color{1.0f};    // the vertex colour (white where the mesh has none)
  float footprint = 0.0f;   // the ray's cone width at the hit, in world units
  float cone_spread = 0.0f; // the ray's, passed on to the reflected and refracted rays
  float uv_scale[2]{};      // sqrt(uv area / world area) of the hit's triangle, each set (0 where the material reads no texture)
};

SurfaceHit surface_hit(const Scene& scene, const Ray& ray, const Hit& hit);

// The local part of a node: what does not depend on other rays, split so that a light's
// term can be dropped when its shadow ray becomes blocked, and the weights and rays of
// the reflected and refracted children.
struct LocalShading {
  glm::vec3 base{0.0f};                          // emission + ambient
  // Unshadowed term of each light; only the entries whose bit is set in `lit` are
  // written (left uninitialised otherwise: zeroing them costs more than the shading).
  std::array<glm::vec3, kMaxLights> light;
  LightMask lit = 0;                             // lights whose term is non-zero: they need a shadow ray
  glm::vec3 reflect_weight{0.0f};
  glm::vec3 refract_weight{0.0f};
  Ray reflected;                                 // valid if reflect_weight != 0
  Ray refracted;                                 // valid if refract_weight != 0
};

// The material's colours at a hit, after its textures and vertex colour.
// A blended material (alphaMode BLEND, OBJ dissolve) covers `coverage` of the light: its
// colours are scaled by it, and the rest joins its transmission, which goes straight on.
struct Surface {
  glm::vec3 diffuse, specular, reflectance, transmission, emission;
  float shininess;
  float occlusion;       // of the ambient term
  float clearcoat;       // the coat's mirror weight
  float coverage = 1.0f;
  bool straight = false; // transmission without refraction (a blended material)
};
Surface surface_of(const Scene& scene, const SurfaceHit& hit);

LocalShading shade_local(const Scene& scene, const SurfaceHit& hit, const glm::vec3& ray_dir);

// The rays of a hit's children alone, without shading it: what only the surface's shape,
// the ray and the material's index decide. Bit for bit the rays shade_local() spawns,
// where it spawns them; refracted_ray has none on total internal reflection.
Ray reflected_ray(const Scene& scene, const SurfaceHit& hit, const glm::vec3& ray_dir);
std::optional<Ray> refracted_ray(const Scene& scene, const SurfaceHit& hit, const glm::vec3& ray_dir);

// The shadow ray from a hit to light l, and the point every shadow ray of a hit starts at.
Ray shadow_ray(const Scene& scene, const SurfaceHit& hit, int light);
glm::vec3 shadow_origin(const Scene& scene, const SurfaceHit& hit);

bool has_weight(const glm::vec3& w);

// The radiance of a ray that leaves the scene going along `dir` (unit length).
glm::vec3 background_radiance(const SceneDesc& scene, const glm::vec3& dir);

// The radiance of a node: base, then each visible light in order, then reflection, then
// refraction. Children that have no weight are not added.
glm::vec3 combine(const LocalShading& s, LightMask visible, const glm::vec3& reflected,
                  const glm::vec3& refracted);

}  // namespace splitray
