// Analytic scenes: the tracer's radiance against closed forms of the shading model
// (docs/shading.md).
#include <cmath>

#include <glm/gtc/matrix_transform.hpp>
#include <gtest/gtest.h>

#include "core/scene_builders.h"
#include "core/tracer.h"

namespace splitray {
namespace {

glm::vec3 trace_one(const SceneDesc& desc, const Ray& ray, int depth) {
  Scene scene(desc);
  Tracer tracer(scene, depth);
  RayCounts counts;
  return tracer.trace(ray, 0, counts);
}

void expect_near(const glm::vec3& got, const glm::vec3& want, float tol) {
  EXPECT_NEAR(got.x, want.x, tol);
  EXPECT_NEAR(got.y, want.y, tol);
  EXPECT_NEAR(got.z, want.z, tol);
}

SceneDesc empty_scene() {
  SceneDesc s;
  s.ambient = glm::vec3(0.0f);
  s.background = glm::vec3(0.0f);
  s.camera = {.eye = {0, 0, 5}, .target = {0, 0, 0}};
  return s;
}

TEST(Analytic, DiffuseSphereUnderPointLight) {
  SceneDesc s = empty_scene();
  const glm::vec3 kd{0.5f, 0.4f, 0.3f};
  const MaterialId m = s.add_material({.name = "white", .diffuse = kd});
  add_object(s, "sphere", sphere_mesh({0, 0, 0}, 1.0f, 256, m));
  const glm::vec3 light_pos{2.0f, 3.0f, 6.0f};
  const float intensity = 80.0f;
  s.lights.push_back({.name = "p", .type = Light::Type::Point, .position = light_pos, .intensity = glm::vec3(intensity)});
  s.ambient = glm::vec3(0.1f);

  Scene scene(s);
  Tracer tracer(scene, 1);
  const glm::vec3 eye{0, 0, 5};
  for (glm::vec3 aim : {glm::vec3(0, 0, 1), glm::vec3(0.3f, 0.2f, 0.9f), glm::vec3(0.6f, -0.3f, 0.5f)}) {
    // The ray towards a point on the unit sphere; its closest hit on the true sphere.
    Ray ray{eye, glm::normalize(aim - eye)};
    const float b = glm::dot(ray.org, ray.dir), c = glm::dot(ray.org, ray.org) - 1.0f;
    const float t = -b - std::sqrt(b * b - c);
    const glm::vec3 p = ray.org + t * ray.dir, n = glm::normalize(p);
    const glm::vec3 to_light = light_pos - p;
    const float ndotl = std::max(0.0f, glm::dot(n, glm::normalize(to_light)));
    const glm::vec3 want = s.ambient * kd + kd * intensity * ndotl / glm::dot(to_light, to_light);
    RayCounts counts;
    const glm::vec3 got = tracer.trace(ray, 0, counts);
    SCOPED_TRACE("aim " + std::to_string(aim.x) + "," + std::to_string(aim.y));
    expect_near(got, want, 2e-3f * std::max(1.0f, want.x));
    EXPECT_EQ(counts.shadow, 1u);
  }
}

TEST(Analytic, MirrorReflectsAKnownColour) {
  SceneDesc s = empty_scene();
  const glm::vec3 kr{0.8f, 0.7f, 0.6f}, emit{0.2f, 0.6f, 0.9f};
  const MaterialId mirror = s.add_material({.name = "mirror", .diffuse = glm::vec3(0.0f), .reflectance = kr});
  const MaterialId glow = s.add_material({.name = "glow", .diffuse = glm::vec3(0.0f), .emission = emit});
  add_object(s, "mirror", quad_mesh({0, 0, 0}, {4, 0, 0}, {0, 4, 0}, mirror));  // faces +z
  add_object(s, "wall", quad_mesh({0, 0, 10}, {-20, 0, 0}, {0, 20, 0}, glow));   // faces -z, behind the eye
  s.background = {0.01f, 0.02f, 0.03f};
  const Ray ray{{0.5f, 0.25f, 5.0f}, glm::normalize(glm::vec3(0.1f, -0.05f, -1.0f))};
  expect_near(trace_one(s, ray, 1), kr * emit, 1e-6f);
  // At depth 0 there is no reflected ray: the mirror shows only its own (black) surface.
  expect_near(trace_one(s, ray, 0), glm::vec3(0.0f), 1e-6f);
  // Without the wall, the reflected ray leaves the scene and brings the background.
  s.objects.pop_back();
  expect_near(trace_one(s, ray, 1), kr * s.background, 1e-6f);
}

TEST(Analytic, GlassSlabOffsetsTheRay) {
  // A slab of thickness h and index 1.5; a ray at angle theta leaves it parallel,
  // shifted sideways by h sin(theta - theta_t) / cos(theta_t). A small emitter sits where
  // the shifted ray lands; the straight line would miss it.
  const float h = 1.0f, ior = 1.5f, theta = glm::radians(40.0f);
  const float theta_t = std::asin(std::sin(theta) / ior);
  const float shift = h * std::sin(theta - theta_t) / std::cos(theta_t);
  const glm::vec3 dir{std::sin(theta), 0.0f, -std::cos(theta)};
  const glm::vec3 entry{0.0f, 0.0f, h / 2};
  const glm::vec3 exit = entry + glm::vec3(h * std::tan(theta_t), 0, -h);
  const float target_z = -h / 2 - 2.0f;
  const glm::vec3 landing = exit + dir * (2.0f / std::cos(theta));
  const glm::vec3 straight = entry + dir * ((h + 2.0f) / std::cos(theta));
  ASSERT_GT(glm::distance(landing, straight), 0.3f);
  EXPECT_NEAR(glm::distance(landing, straight) * std::cos(theta), shift, 1e-5f);

  const glm::vec3 T{0.9f}, E{1.0f, 0.5f, 0.25f};
  auto scene_with_ior = [&](float n) {
    SceneDesc s = empty_scene();
    const MaterialId glass = s.add_material({.name = "glass", .diffuse = glm::vec3(0.0f), .transmission = T, .ior = n});
    const MaterialId glow = s.add_material({.name = "glow", .diffuse = glm::vec3(0.0f), .emission = E});
    add_object(s, "slab", box_mesh({-20, -20, -h / 2}, {20, 20, h / 2}, glass));
    add_object(s, "target", quad_mesh({landing.x, 0, target_z}, {0.1f, 0, 0}, {0, 0.1f, 0}, glow));
    return s;
  };
  const Ray ray{entry - 3.0f * dir, dir};
  // Schlick's Fresnel at the entry; the exit sees the same angle pair, so the same F.
  const float r0 = std::pow((1.0f - ior) / (1.0f + ior), 2.0f);
  const float f = r0 + (1.0f - r0) * std::pow(1.0f - std::cos(theta), 5.0f);
  const glm::vec3 want = T * (1.0f - f) * T * (1.0f - f) * E;
  expect_near(trace_one(scene_with_ior(ior), ray, 2), want, 1e-4f);
  // With index 1 the ray goes straight through and misses the emitter.
  expect_near(trace_one(scene_with_ior(1.0f), ray, 2), glm::vec3(0.0f), 1e-6f);
  // Depth 1 ends inside the slab: the emitter is not reached.
  expect_near(trace_one(scene_with_ior(ior), ray, 1), glm::vec3(0.0f), 1e-6f);
}

TEST(Analytic, OccluderRemovesExactlyThatLightsTerm) {
  SceneDesc s = empty_scene();
  s.ambient = glm::vec3(0.05f);
  const glm::vec3 kd{0.7f, 0.6f, 0.5f};
  const MaterialId floor = s.add_material({.name = "floor", .diffuse = kd});
  add_object(s, "floor", quad_mesh({0, 0, 0}, {10, 0, 0}, {0, 0, -10}, floor));  // faces +y
  const glm::vec3 l1{0, 4, 0}, l2{3, 5, 1};
  s.lights.push_back({.name = "l1", .type = Light::Type::Point, .position = l1, .intensity = glm::vec3(20.0f)});
  s.lights.push_back({.name = "l2", .type = Light::Type::Point, .position = l2, .intensity = glm::vec3(30.0f)});
  const glm::vec3 p{0, 0, 0};
  const Ray ray{{0.0f, 2.0f, 2.0f}, glm::normalize(p - glm::vec3(0.0f, 2.0f, 2.0f))};
  auto term = [&](const glm::vec3& l, float i) {
    const glm::vec3 d = l - p;
    return kd * i * glm::normalize(d).y / glm::dot(d, d);
  };
  const glm::vec3 lit = trace_one(s, ray, 1);
  expect_near(lit, s.ambient * kd + term(l1, 20.0f) + term(l2, 30.0f), 1e-5f);

  const MaterialId dark = s.add_material({.name = "dark", .diffuse = glm::vec3(0.1f)});
  add_object(s, "occluder", box_mesh({-0.3f, 1.8f, -0.3f}, {0.3f, 2.0f, 0.3f}, dark));  // between p and l1 only
  const glm::vec3 shadowed = trace_one(s, ray, 1);
  expect_near(shadowed, s.ambient * kd + term(l2, 30.0f), 1e-5f);
  expect_near(lit - shadowed, term(l1, 20.0f), 1e-5f);
}

TEST(Analytic, DirectionalLightAndBlinnPhongHighlight) {
  SceneDesc s = empty_scene();
  const glm::vec3 kd{0.2f}, ks{0.5f};
  const float shininess = 20.0f;
  const MaterialId m = s.add_material({.name = "shiny", .diffuse = kd, .specular = ks, .shininess = shininess});
  add_object(s, "floor", quad_mesh({0, 0, 0}, {10, 0, 0}, {0, 0, -10}, m));
  const glm::vec3 dir = glm::normalize(glm::vec3(0.3f, -1.0f, 0.2f));
  s.lights.push_back({.name = "sun", .type = Light::Type::Directional, .direction = dir, .intensity = glm::vec3(2.0f)});
  const Ray ray{{-1.0f, 3.0f, 2.0f}, glm::normalize(glm::vec3(1.0f, -3.0f, -2.0f))};
  const glm::vec3 n{0, 1, 0}, l = -dir, v = -ray.dir;
  const glm::vec3 half_vec = glm::normalize(l + v);
  const glm::vec3 want = 2.0f * (kd * glm::dot(n, l) + ks * std::pow(glm::dot(n, half_vec), shininess));
  expect_near(trace_one(s, ray, 1), want, 1e-5f);
}

}  // namespace
}  // namespace splitray
