#include "core/shading.h"

#include "core/pbr.h"

#include <algorithm>
#include <array>
#include <cmath>

namespace splitray {

bool has_weight(const glm::vec3& w) { return w.x > 0.0f || w.y > 0.0f || w.z > 0.0f; }

glm::vec3 background_radiance(const SceneDesc& scene, const glm::vec3& dir) {
  if (!scene.sky) return scene.background;
  const float t = std::clamp(0.5f * (glm::dot(dir, scene.sky->up) + 1.0f), 0.0f, 1.0f);
  return scene.background + t * (scene.sky->zenith - scene.background);
}

namespace {

// The texture a reference names, read at the hit with the filter width of its footprint.
glm::vec4 read(const SceneDesc& desc, const TextureRef& ref, const SurfaceHit& hit) {
  const TextureImage& img = *desc.textures[static_cast<std::size_t>(ref.image)];
  const float texels = hit.footprint * hit.uv_scale[ref.texcoord] *
                       std::sqrt(std::abs(ref.scale.x * ref.scale.y)) *
                       static_cast<float>(std::max(img.levels[0].width, img.levels[0].height));
  return sample_texture(img, ref, transform_uv(ref, hit.uv[ref.texcoord]), texels);
}

// The shading normal n bent by the material's normal map: tangent along +u of the
// triangle's texture coordinates, bitangent n x tangent towards -v (the image's up, as
// glTF's green-up maps say), flipped where the coordinates are mirrored.
glm::vec3 normal_mapped(const Scene& scene, const Material& mat, const SurfaceHit& s, const Mesh& mesh,
                        const std::array<std::uint32_t, 3>& v, const glm::vec3& e1, const glm::vec3& e2,
                        const ObjectXform& xf, const glm::vec3& n) {
  const std::vector<glm::vec2>& uv = mat.normal_texture.texcoord == 0 ? mesh.uv0 : mesh.uv1;
  if (uv.empty()) return n;
  const glm::vec2 d1 = uv[v[1]] - uv[v[0]], d2 = uv[v[2]] - uv[v[0]];
  const float det = d1.x * d2.y - d1.y * d2.x;
  if (!(std::abs(det) > 0.0f)) return n;
  const glm::mat3 m(xf.to_world);
  const glm::vec3 dpdu = m * ((d2.y * e1 - d1.y * e2) / det), dpdv = m * ((d1.x * e2 - d2.x * e1) / det);
  glm::vec3 t = dpdu - glm::dot(dpdu, n) * n;
  if (!(glm::dot(t, t) > 0.0f)) return n;
  t = glm::normalize(t);
  glm::vec3 b = glm::cross(n, t);
  if (glm::dot(b, dpdv) > 0.0f) b = -b;
  glm::vec3 tex = glm::vec3(read(scene.desc(), mat.normal_texture, s)) * 2.0f - 1.0f;
  tex.x *= mat.normal_scale;
  tex.y *= mat.normal_scale;
  const glm::vec3 bent = tex.x * t + tex.y * b + tex.z * n;
  return glm::dot(bent, bent) > 0.0f ? glm::normalize(bent) : n;
}

}  // namespace

SurfaceHit surface_hit(const Scene& scene, const Ray& ray, const Hit& hit) {
  const ObjectDesc& obj = scene.object(hit.object);
  const ObjectXform& xf = scene.xform(hit.object);
  const Mesh& mesh = obj.mesh;
  const std::uint32_t i0 = mesh.indices[3 * hit.prim], i1 = mesh.indices[3 * hit.prim + 1],
                      i2 = mesh.indices[3 * hit.prim + 2];

  SurfaceHit s;
  s.object = hit.object;
  s.material = mesh.materials[hit.prim];
  s.position = ray.org + hit.t * ray.dir;

  const glm::vec3 e1 = mesh.positions[i1] - mesh.positions[i0];
  const glm::vec3 e2 = mesh.positions[i2] - mesh.positions[i0];
  glm::vec3 ng = glm::normalize(xf.normal_to_world * glm::cross(e1, e2));
  glm::vec3 ns = ng;
  const float w = 1.0f - hit.u - hit.v;
  if (!mesh.normals.empty()) {
    glm::vec3 n = w * mesh.normals[i0] + hit.u * mesh.normals[i1] + hit.v * mesh.normals[i2];
    if (glm::dot(n, n) > 0.0f) ns = glm::normalize(xf.normal_to_world * n);
  }
  // What textures read: the coordinates at the hit, and how many uv units a world unit
  // spans there (the triangle's uv area over its world area), for the filter width.
  s.footprint = ray.cone_width + ray.cone_spread * hit.t;
  s.cone_spread = ray.cone_spread;
  // (The scale only where the material reads a texture: nothing else looks at it.)
  if (!mesh.uv0.empty() || !mesh.uv1.empty()) {
    const bool textured = scene.textured(s.material);
    const glm::mat3 m(xf.to_world);
    const float world = textured ? glm::length(glm::cross(m * e1, m * e2)) : 0.0f;
    const std::vector<glm::vec2>* sets[2] = {&mesh.uv0, &mesh.uv1};
    for (int k = 0; k < 2; ++k) {
      const auto& uv = *sets[k];
      if (uv.empty()) continue;
      s.uv[k] = w * uv[i0] + hit.u * uv[i1] + hit.v * uv[i2];
      if (!textured) continue;
      const glm::vec2 d1 = uv[i1] - uv[i0], d2 = uv[i2] - uv[i0];
      const float area = std::abs(d1.x * d2.y - d1.y * d2.x);
      s.uv_scale[k] = world > 0.0f ? std::sqrt(area / world) : 0.0f;
    }
  }
  if (!mesh.colors.empty()) s.color = w * mesh.colors[i0] + hit.u * mesh.colors[i1] + hit.v * mesh.colors[i2];
  if (const Material& mat = scene.material(s.material); mat.normal_texture.present())
    ns = normal_mapped(scene, mat, s, mesh, {i0, i1, i2}, e1, e2, xf, ns);
  s.entering = glm::dot(ray.dir, ng) < 0.0f;
  if (!s.entering) {
    ng = -ng;
    ns = -ns;
  }
  // An interpolated normal can lean past the silhouette; keep it on the ray's side.
  if (glm::dot(ns, ray.dir) > 0.0f) ns = ng;
  s.normal = ns;
  s.geom_normal = ng;
  return s;
}

namespace {

float schlick(float cos_theta, float n1, float n2) {
  float r0 = (n1 - n2) / (n1 + n2);
  r0 *= r0;
  float m = 1.0f - cos_theta;
  return r0 + (1.0f - r0) * m * m * m * m * m;
}

// The geometry of a hit's children: what the surface's shape, the ray and the material's
// index decide, and nothing of its colours. shade_local() weighs these rays; the split
// path builds them alone (reflected_ray, refracted_ray), the same bit for bit.
float incidence_cosine(const SurfaceHit& hit, const glm::vec3& d) {
  return std::min(1.0f, std::max(0.0f, glm::dot(hit.normal, -d)));
}

// A child ray from a hit: it goes on from the footprint there, as off a flat mirror.
Ray child_ray(const SurfaceHit& hit, const glm::vec3& org, const glm::vec3& dir) {
  Ray r;
  r.org = org;
  r.dir = dir;
  r.cone_width = hit.footprint;
  r.cone_spread = hit.cone_spread;
  return r;
}

Ray mirror_ray(const Scene& scene, const SurfaceHit& hit, const glm::vec3& d, float cos_i) {
  return child_ray(hit, hit.position + scene.epsilon() * hit.geom_normal, glm::normalize(d + 2.0f * cos_i * hit.normal));
}

Ray straight_ray(const Scene& scene, const SurfaceHit& hit, const glm::vec3& d) {
  return child_ray(hit, hit.position - scene.epsilon() * hit.geom_normal, d);
}

struct Snell {
  float eta;        // n1 / n2
  bool total;       // total internal reflection: no refracted ray
  float cos_t = 0;  // of the refracted ray, unless total
};

Snell snell_at(const Material& mat, const SurfaceHit& hit, float cos_i) {
  const float eta = hit.entering ? 1.0f / mat.ior : mat.ior;
  const float sin2_t = eta * eta * (1.0f - cos_i * cos_i);
  if (sin2_t >= 1.0f) return {eta, true};
  return {eta, false, std::sqrt(1.0f - sin2_t)};
}

Ray snell_ray(const Scene& scene, const SurfaceHit& hit, const glm::vec3& d, float cos_i, const Snell& snell) {
  return child_ray(hit, hit.position - scene.epsilon() * hit.geom_normal,
                   glm::normalize(snell.eta * d + (snell.eta * cos_i - snell.cos_t) * hit.normal));
}

}  // namespace

Surface surface_of(const Scene& scene, const SurfaceHit& hit) {
  const Material& m = scene.material(hit.material);
  const SceneDesc& desc = scene.desc();
  Surface f{m.diffuse, m.specular, m.reflectance, m.transmission, m.emission, m.shininess, 1.0f, m.clearcoat};
  auto texel = [&](const TextureRef& ref) { return ref.present() ? read(desc, ref, hit) : glm::vec4(1.0f); };
  const glm::vec4 base = texel(m.base_color_texture);
  const glm::vec3 tint = hit.color * glm::vec3(base);
  const bool specular_maps = m.specular_texture.present() || m.specular_weight_texture.present();
  if (m.pbr && (m.metal_rough_texture.present() || specular_maps)) {
    // The glTF mapping anew, with this hit's metallic, roughness, base and specular colour.
    const glm::vec4 mr = texel(m.metal_rough_texture);
    const glm::vec3 f0 = dielectric_f0(m.pbr->specular_color * glm::vec3(texel(m.specular_texture)),
                                       m.pbr->specular * texel(m.specular_weight_texture).a);
    const WhittedColours<float> w =
        whitted_from_pbr(m.pbr->base * tint, std::clamp(m.pbr->metallic * mr.b, 0.0f, 1.0f),
                         std::clamp(m.pbr->roughness * mr.g, 0.0f, 1.0f), m.pbr->transmission, f0);
    f.diffuse = w.diffuse;
    f.specular = w.specular;
    f.reflectance = w.reflectance;
    f.transmission = w.transmission;
    f.shininess = w.shininess;
  } else {
    if (tint != glm::vec3(1.0f)) {
      f.diffuse *= tint;
      f.transmission *= tint;
      const glm::vec3 metal_tint = glm::mix(glm::vec3(1.0f), tint, m.metallic);
      f.specular *= metal_tint;
      f.reflectance *= metal_tint;
    }
    if (m.specular_texture.present()) {
      const glm::vec3 ks(texel(m.specular_texture));
      f.specular *= ks;
      f.reflectance *= ks;
    }
  }
  if (m.shininess_texture.present())
    f.shininess = std::clamp(f.shininess * texel(m.shininess_texture).r, 1.0f, 10000.0f);
  if (m.emissive_texture.present()) f.emission *= glm::vec3(texel(m.emissive_texture));
  if (m.occlusion_texture.present()) f.occlusion = texel(m.occlusion_texture).r;
  if (m.alpha_mode == AlphaMode::Blend) {
    const float a = std::clamp(m.alpha * base.a * texel(m.alpha_texture).r, 0.0f, 1.0f);
    f.coverage = a;
    f.straight = true;
    f.diffuse *= a;
    f.specular *= a;
    f.reflectance *= a;
    f.emission *= a;
    f.clearcoat *= a;
    f.transmission = a * f.transmission + glm::vec3(1.0f - a);
  }
  return f;
}

LocalShading shade_local(const Scene& scene, const SurfaceHit& hit, const glm::vec3& d) {
  const Material& mat = scene.material(hit.material);
  const Surface m = surface_of(scene, hit);
  const SceneDesc& desc = scene.desc();
  const glm::vec3 n = hit.normal;
  const glm::vec3 v = -d;

  LocalShading s;
  s.base = m.emission + m.occlusion * desc.ambient * m.diffuse;

  const auto& lights = scene.lights();
  for (std::size_t l = 0; l < lights.size(); ++l) {
    const Light& light = lights[l];
    glm::vec3 to_light;
    glm::vec3 radiance = light.intensity;
    if (light.type == Light::Type::Point) {
      glm::vec3 delta = light.position - hit.position;
      float dist2 = glm::dot(delta, delta);
      if (dist2 <= 0.0f) continue;
      to_light = delta / std::sqrt(dist2);
      if (light.falls_off) radiance /= dist2;
    } else {
      to_light = scene.toward_light(static_cast<int>(l));
    }
    float ndotl = glm::dot(n, to_light);
    if (ndotl <= 0.0f || glm::dot(hit.geom_normal, to_light) <= 0.0f) continue;
    glm::vec3 term = m.diffuse * ndotl;
    if (has_weight(m.specular)) {
      glm::vec3 h = glm::normalize(to_light + v);
      float ndoth = glm::dot(n, h);
      if (ndoth > 0.0f) term += m.specular * std::pow(ndoth, m.shininess);
    }
    term *= radiance;
    if (!has_weight(term)) continue;
    s.light[l] = term;
    s.lit |= LightMask{1} << l;
  }

  const float cos_i = incidence_cosine(hit, d);
  glm::vec3 reflect_weight = m.reflectance;
  // A clear coat: a dielectric film (ior 1.5) over the surface, mirroring by Fresnel.
  if (m.clearcoat > 0.0f && hit.entering) reflect_weight += glm::vec3(m.clearcoat * schlick(cos_i, 1.0f, 1.5f));
  if (m.straight && has_weight(m.transmission)) {
    // Blended: the light the surface does not cover goes on as if it were not there.
    s.refract_weight = m.transmission;
    s.refracted = straight_ray(scene, hit, d);
  } else if (has_weight(m.transmission)) {
    // Fresnel (Schlick) splits the transmitted share between reflection and refraction.
    const Snell snell = snell_at(mat, hit, cos_i);
    if (snell.total) {
      reflect_weight += m.transmission;  // total internal reflection
    } else {
      const float n1 = hit.entering ? 1.0f : mat.ior, n2 = hit.entering ? mat.ior : 1.0f;
      const float f = schlick(n1 <= n2 ? cos_i : snell.cos_t, n1, n2);
      reflect_weight += m.transmission * f;
      s.refract_weight = m.transmission * (1.0f - f);
      s.refracted = snell_ray(scene, hit, d, cos_i, snell);
    }
  }
  if (has_weight(reflect_weight)) {
    s.reflect_weight = reflect_weight;
    s.reflected = mirror_ray(scene, hit, d, cos_i);
  }
  return s;
}

Ray reflected_ray(const Scene& scene, const SurfaceHit& hit, const glm::vec3& d) {
  return mirror_ray(scene, hit, d, incidence_cosine(hit, d));
}

std::optional<Ray> refracted_ray(const Scene& scene, const SurfaceHit& hit, const glm::vec3& d) {
  // What surface_of() makes of the material: a blended one's transmission goes straight on.
  const Material& mat = scene.material(hit.material);
  if (mat.alpha_mode == AlphaMode::Blend) return straight_ray(scene, hit, d);
  const float cos_i = incidence_cosine(hit, d);
  const Snell snell = snell_at(mat, hit, cos_i);
  if (snell.total) return std::nullopt;
  return snell_ray(scene, hit, d, cos_i, snell);
}

glm::vec3 shadow_origin(const Scene& scene, const SurfaceHit& hit) {
  return hit.position + scene.epsilon() * hit.geom_normal;
}

Ray shadow_ray(const Scene& scene, const SurfaceHit& hit, int light) {
  const Light& l = scene.lights()[light];
  Ray r;
  r.org = shadow_origin(scene, hit);
  if (l.type == Light::Type::Point) {
    glm::vec3 delta = l.position - r.org;
    float dist = glm::length(delta);
    r.dir = delta / dist;
    r.tfar = dist * (1.0f - 1e-5f);
  } else {
    r.dir = scene.toward_light(light);
  }
  return r;
}

glm::vec3 combine(const LocalShading& s, LightMask visible, const glm::vec3& reflected, const glm::vec3& refracted) {
  glm::vec3 c = s.base;
  LightMask mask = visible & s.lit;
  for (int l = 0; mask; ++l, mask >>= 1)
    if (mask & 1u) c += s.light[l];
  if (has_weight(s.reflect_weight)) c += s.reflect_weight * reflected;
  if (has_weight(s.refract_weight)) c += s.refract_weight * refracted;
  return c;
}

}  // namespace splitray
