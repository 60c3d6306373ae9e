#include "core/gbuffer.h"

#include <cmath>

#include <glm/gtc/packing.hpp>

#include "core/camera.h"
#include "core/culling.h"
#include "core/shading.h"

namespace splitray {

void Beam::add(const glm::vec3& org, const glm::vec3& direction, float t) {
  origin.add(org);
  dir.add(direction);
  tmax = std::max(tmax, t);
  if (std::isinf(t)) {
    // A ray without end: its box is unbounded along every axis it moves on.
    for (int i = 0; i < 3; ++i) {
      if (direction[i] > 0.0f) box.hi[i] = std::numeric_limits<float>::infinity();
      if (direction[i] < 0.0f) box.lo[i] = -std::numeric_limits<float>::infinity();
    }
    box.lo = glm::min(box.lo, org);
    box.hi = glm::max(box.hi, org);
  } else {
    box.add(org);
    box.add(org + t * direction);
  }
}

void Beam::add_segment(const glm::vec3& org, const glm::vec3& direction, float smax, float position_margin,
                       float dir_margin) {
  const glm::vec3 lo_dir = direction - dir_margin, hi_dir = direction + dir_margin;
  origin.add(org - position_margin);
  origin.add(org + position_margin);
  dir.add(lo_dir);
  dir.add(hi_dir);
  tmax = std::max(tmax, smax);
  if (std::isfinite(smax)) {
    // The box that segment_may_hit tests first: the segment's, grown by the margins.
    const glm::vec3 end = org + smax * direction;
    const float grow = position_margin + smax * dir_margin;
    box.add(glm::min(org, end) - grow);
    box.add(glm::max(org, end) + grow);
    return;
  }
  // Without end: unbounded along every axis that some direction of the widened set moves on.
  box.add(org - position_margin);
  box.add(org + position_margin);
  for (int i = 0; i < 3; ++i) {
    if (hi_dir[i] > 0.0f) box.hi[i] = std::numeric_limits<float>::infinity();
    if (lo_dir[i] < 0.0f) box.lo[i] = -std::numeric_limits<float>::infinity();
  }
}

void Beam::widen(float position_margin, float dir_margin) {
  if (empty()) return;
  origin = expanded(origin, position_margin);
  box = expanded(box, position_margin);
  dir = expanded(dir, dir_margin);
  if (std::isinf(tmax)) {
    // Unbounded along every axis that some direction of the widened set moves on.
    for (int i = 0; i < 3; ++i) {
      if (dir.hi[i] > 0.0f) box.hi[i] = std::numeric_limits<float>::infinity();
      if (dir.lo[i] < 0.0f) box.lo[i] = -std::numeric_limits<float>::infinity();
    }
  }
}

bool Beam::may_hit(const Bounds& target) const {
  return !empty() && overlaps(box, target) && beam_may_hit(origin, dir, tmax, target);
}

void add_shadow_ray(Beam& beam, const Light& light, const glm::vec3& origin) {
  if (light.type == Light::Type::Point)
    beam.add(origin, light.position - origin, 1.0f);
  else
    beam.add(origin, -glm::normalize(light.direction), std::numeric_limits<float>::infinity());
}

bool ViewState::serves(const Scene& scene, const Camera& cam, int w, int h, int d,
                       const std::vector<ObjectId>& sel) const {
  return camera == cam && serves_another_camera(scene, w, h, d, sel);
}

bool ViewState::serves_another_camera(const Scene& scene, int w, int h, int d, const std::vector<ObjectId>& sel) const {
  if (width != w || height != h || depth != d || selection != sel || view_height != 0) return false;
  if (transforms.size() != scene.object_count()) return false;
  for (ObjectId id = 0; id < scene.object_count(); ++id) {
    if (std::binary_search(selection.begin(), selection.end(), id)) continue;
    if (transforms[id] != scene.transform(id)) return false;
  }
  return true;
}

LayerShape GBuffer::shape() const {
  return {pixels(), nodes(), tile_count(width(), height()), static_cast<std::size_t>(std::max(0, light_count))};
}

std::span<const std::uint8_t> GBuffer::layer_bytes(int layer) const {
  auto bytes = [](auto span) {
    return std::span<const std::uint8_t>(reinterpret_cast<const std::uint8_t*>(span.data()), span.size_bytes());
  };
  switch (layer) {
    case kRadiance:
      return bytes(radiance);
    case kPrimaryT:
      return bytes(primary_t);
    case kTileStart:
      return bytes(tile_start);
    case kObject:
      return bytes(object);
    case kVisible:
      return bytes(visible);
    case kChildren:
      return bytes(children);
    case kDirOct:
      return bytes(dir_oct);
    case kTHalf:
      return bytes(t_half);
    case kTiles:
      return bytes(tile_beams);
  }
  return {};
}

bool GBuffer::consistent() const {
  const LayerShape s = shape();
  bool ok = tiles_x == tiles_along(width()) && tiles_y == tiles_along(height()) &&
            s.pixels == static_cast<std::size_t>(width()) * static_cast<std::size_t>(height()) && s.nodes >= s.pixels;
  for (int i = 0; i < kLayerCount; ++i) ok = ok && layer_bytes(i).size() == s.bytes(i);
  return ok;
}

double GBuffer::bytes_per_pixel() const {
  if (pixels() == 0) return 0.0;
  std::size_t bytes = 0;
  for (int i = 0; i < kLayerCount; ++i) bytes += layer_bytes(i).size();
  return static_cast<double>(bytes) / static_cast<double>(pixels());
}

std::uint32_t encode_oct(const glm::vec3& n) {
  glm::vec2 p = glm::vec2(n.x, n.y) / (std::abs(n.x) + std::abs(n.y) + std::abs(n.z));
  if (n.z < 0.0f) {
    glm::vec2 s{p.x >= 0.0f ? 1.0f : -1.0f, p.y >= 0.0f ? 1.0f : -1.0f};
    p = (1.0f - glm::abs(glm::vec2(p.y, p.x))) * s;
  }
  return glm::packSnorm2x16(p);
}

glm::vec3 decode_oct(std::uint32_t code) {
  const glm::vec2 p = glm::unpackSnorm2x16(code);
  glm::vec3 n{p.x, p.y, 1.0f - std::abs(p.x) - std::abs(p.y)};
  if (n.z < 0.0f) {
    const float x = n.x, y = n.y;
    n.x = (1.0f - std::abs(y)) * (x >= 0.0f ? 1.0f : -1.0f);
    n.y = (1.0f - std::abs(x)) * (y >= 0.0f ? 1.0f : -1.0f);
  }
  return glm::normalize(n);
}

std::uint16_t encode_half(float x) {
  // Round up so that a stored length never falls short of the true one.
  const std::uint16_t h = glm::packHalf1x16(x);
  return decode_half(h) < x && !std::isinf(x) ? static_cast<std::uint16_t>(h + 1) : h;
}

float decode_half(std::uint16_t h) { return glm::unpackHalf1x16(h); }

void write_gbuffer_exr(const std::string& path, const Scene& scene, const GBuffer& g) {
  const std::size_t n = g.pixels();
  const float inf = std::numeric_limits<float>::infinity();
  // Two layers (primary hits, reflection hits) of 9 channels each.
  constexpr int kChannels = 9;
  std::vector<float> layers[2];
  for (auto& l : layers) l.assign(n * kChannels, 0.0f);
  // And the primary hit's texture coordinates and base colour, as film AOVs name them.
  constexpr int kSurface = 5;
  std::vector<float> surface(n * kSurface, 0.0f);
  const CameraRays rays(g.state.camera, g.width(), g.height());
  for (std::size_t t = 0; t < g.tiles(); ++t)
    g.for_each_tree(t, [&](const TreeAt& at) {
      Ray ray = rays.primary(at.x, at.y);
      std::size_t node = at.first;
      for (auto& l : layers) {
        float* c = &l[at.pixel * kChannels];
        c[3] = inf;
        c[7] = c[8] = -1.0f;
      }
      for (int layer = 0; layer < 2; ++layer) {
        float* c = &layers[layer][at.pixel * kChannels];
        const std::uint16_t obj = g.object[node];
        if (obj == GBuffer::kMiss) break;
        const std::optional<Hit> hit = intersect(scene.solo(obj).handle(), ray);
        if (!hit) break;
        const SurfaceHit sh = surface_hit(scene, ray, *hit);
        c[0] = sh.position.x, c[1] = sh.position.y, c[2] = sh.position.z;
        c[3] = hit->t;
        c[4] = sh.normal.x, c[5] = sh.normal.y, c[6] = sh.normal.z;
        c[7] = static_cast<float>(obj);
        c[8] = static_cast<float>(sh.material);
        if (layer == 0) {
          const Surface f = surface_of(scene, sh);
          float* a = &surface[at.pixel * kSurface];
          a[0] = sh.uv[0].x, a[1] = sh.uv[0].y;
          a[2] = f.diffuse.x, a[3] = f.diffuse.y, a[4] = f.diffuse.z;
        }
        // The reflection layer: the node's reflected child, which follows it where traced.
        if (!(g.children[node] & kReflectedChild)) break;
        ray = shade_local(scene, sh, ray.dir).reflected;
        ++node;
      }
    });
  const char* names[kChannels] = {"P.X", "P.Y", "P.Z", "Z", "N.X", "N.Y", "N.Z", "objectId", "materialId"};
  std::vector<ExrChannel> channels;
  const float* rgb = &g.radiance.data()->x;
  channels.push_back({"R", rgb + 0, 3});
  channels.push_back({"G", rgb + 1, 3});
  channels.push_back({"B", rgb + 2, 3});
  for (int layer = 0; layer < 2; ++layer)
    for (int c = 0; c < kChannels; ++c)
      channels.push_back({std::string(layer == 0 ? "" : "reflection.") + names[c], layers[layer].data() + c, kChannels});
  const char* surface_names[kSurface] = {"uv.U", "uv.V", "albedo.R", "albedo.G", "albedo.B"};
  for (int c = 0; c < kSurface; ++c) channels.push_back({surface_names[c], surface.data() + c, kSurface});
  write_exr_channels(path, g.width(), g.height(), channels);
}

}  // namespace splitray
