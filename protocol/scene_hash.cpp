// The scene hash that Hello carries (two nodes must have loaded the same scene), and the
// hash of a message's bytes: FNV-1a over what they hold.
#include <bit>
#include <cstdint>
#include <string>
#include <vector>

#include "protocol/messages.h"

namespace splitray::protocol {

namespace {

struct Fnv1a {
  std::uint64_t h = 0xcbf29ce484222325ull;

  void bytes(const void* data, std::size_t n) {
    const auto* p = static_cast<const std::uint8_t*>(data);
    for (std::size_t i = 0; i < n; ++i) h = (h ^ p[i]) * 0x100000001b3ull;
  }
  void u32(std::uint32_t v) { bytes(&v, 4); }
  void u64(std::uint64_t v) { bytes(&v, 8); }
  void f32(float v) { u32(std::bit_cast<std::uint32_t>(v)); }
  void vec3(const glm::vec3& v) { f32(v.x), f32(v.y), f32(v.z); }
  void str(const std::string& s) {
    u64(s.size());
    bytes(s.data(), s.size());
  }
  void vec2s(const std::vector<glm::vec2>& v) {
    u64(v.size());
    for (const glm::vec2& e : v) f32(e.x), f32(e.y);
  }
  void vec3s(const std::vector<glm::vec3>& v) {
    u64(v.size());
    bytes(v.data(), v.size() * sizeof(glm::vec3));
  }
  void u32s(const std::vector<std::uint32_t>& v) {
    u64(v.size());
    bytes(v.data(), v.size() * sizeof(std::uint32_t));
  }
};

}  // namespace

std::uint64_t scene_hash(const SceneDesc& s) {
  Fnv1a h;
  h.u64(s.objects.size());
  for (const ObjectDesc& o : s.objects) {
    h.str(o.name);
    h.vec3s(o.mesh.positions);
    h.vec3s(o.mesh.normals);
    h.u32s(o.mesh.indices);
    h.u32s(o.mesh.materials);
    h.vec2s(o.mesh.uv0);
    h.vec2s(o.mesh.uv1);
    h.vec3s(o.mesh.colors);
  }
  h.u64(s.materials.size());
  for (const Material& m : s.materials) {
    h.str(m.name);
    h.vec3(m.diffuse);
    h.vec3(m.specular);
    h.f32(m.shininess);
    h.vec3(m.reflectance);
    h.vec3(m.transmission);
    h.f32(m.ior);
    h.vec3(m.emission);
    h.f32(m.metallic);
    h.f32(m.normal_scale);
    h.f32(m.clearcoat);
    h.u32(static_cast<std::uint32_t>(m.alpha_mode));
    h.f32(m.alpha), h.f32(m.alpha_cutoff);
    h.u32(m.pbr ? 1u : 0u);
    if (m.pbr) {
      h.vec3(m.pbr->base);
      h.f32(m.pbr->metallic), h.f32(m.pbr->roughness), h.f32(m.pbr->transmission);
      h.vec3(m.pbr->specular_color), h.f32(m.pbr->specular);
    }
    for (const TextureRef* t : m.textures()) {
      h.u32(static_cast<std::uint32_t>(t->image));
      h.u32(static_cast<std::uint32_t>(t->texcoord));
      h.u32(static_cast<std::uint32_t>(t->wrap_s) | static_cast<std::uint32_t>(t->wrap_t) << 8);
      h.f32(t->offset.x), h.f32(t->offset.y), h.f32(t->scale.x), h.f32(t->scale.y), h.f32(t->rotation);
    }
  }
  h.u64(s.lights.size());
  for (const Light& l : s.lights) {
    h.str(l.name);
    h.u32(static_cast<std::uint32_t>(l.type));
    // Only what the light's type uses: a point light's position (but a headlight's is the
    // eye of the view rendered, not the scene's), a directional light's direction.
    const bool point = l.type == Light::Type::Point;
    h.vec3(point && !l.follows_eye ? l.position : glm::vec3(0.0f));
    h.vec3(point ? glm::vec3(0.0f) : l.direction);
    h.vec3(l.intensity);
    h.u32((l.shadows ? 1u : 0u) | (l.follows_eye ? 2u : 0u) | (l.falls_off ? 0u : 4u));
  }
  h.u64(s.groups.size());
  for (const Group& g : s.groups) {
    h.str(g.name);
    h.u32s(g.objects);
  }
  h.vec3(s.ambient);
  h.vec3(s.background);
  h.u32(s.sky ? 1u : 0u);
  if (s.sky) {
    h.vec3(s.sky->zenith);
    h.vec3(s.sky->up);
  }
  // Textures: each one's colour space, size and texels (its mip levels follow from them).
  h.u64(s.textures.size());
  for (const auto& t : s.textures) {
    h.u32(t->srgb ? 1u : 0u);
    h.u32(static_cast<std::uint32_t>(t->levels[0].width));
    h.u32(static_cast<std::uint32_t>(t->levels[0].height));
    h.bytes(t->levels[0].rgba.data(), t->levels[0].rgba.size());
  }
  return h.h;
}

std::uint64_t message_hash(std::span<const std::uint8_t> bytes) {
  Fnv1a h;
  h.bytes(bytes.data(), bytes.size());
  return h.h;
}

}  // namespace splitray::protocol
