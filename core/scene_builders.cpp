#include "core/scene_builders.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include <glm/gtc/matrix_transform.hpp>

#include "core/error.h"
#include "core/names.h"
#include "core/scene_io.h"

namespace splitray {

namespace {

void add_quad(Mesh& m, const glm::vec3& a, const glm::vec3& b, const glm::vec3& c, const glm::vec3& d,
              MaterialId material) {
  // a b c d counter-clockwise seen from the front.
  const glm::vec3 n = glm::normalize(glm::cross(b - a, c - a));
  const auto base = static_cast<std::uint32_t>(m.positions.size());
  for (const glm::vec3& p : {a, b, c, d}) {
    m.positions.push_back(p);
    m.normals.push_back(n);
  }
  for (std::uint32_t i : {0u, 1u, 2u, 0u, 2u, 3u}) m.indices.push_back(base + i);
  m.materials.push_back(material);
  m.materials.push_back(material);
}

}  // namespace

Mesh quad_mesh(const glm::vec3& center, const glm::vec3& u, const glm::vec3& v, MaterialId material) {
  Mesh m;
  add_quad(m, center - u - v, center + u - v, center + u + v, center - u + v, material);
  return m;
}

Mesh box_mesh(const glm::vec3& lo, const glm::vec3& hi, MaterialId material) {
  Mesh m;
  const glm::vec3 p[8] = {{lo.x, lo.y, lo.z}, {hi.x, lo.y, lo.z}, {hi.x, hi.y, lo.z}, {lo.x, hi.y, lo.z},
                          {lo.x, lo.y, hi.z}, {hi.x, lo.y, hi.z}, {hi.x, hi.y, hi.z}, {lo.x, hi.y, hi.z}};
  add_quad(m, p[4], p[5], p[6], p[7], material);  // +z
  add_quad(m, p[1], p[0], p[3], p[2], material);  // -z
  add_quad(m, p[5], p[1], p[2], p[6], material);  // +x
  add_quad(m, p[0], p[4], p[7], p[3], material);  // -x
  add_quad(m, p[7], p[6], p[2], p[3], material);  // +y
  add_quad(m, p[0], p[1], p[5], p[4], material);  // -y
  return m;
}

Mesh sphere_mesh(const glm::vec3& center, float radius, int segments, MaterialId material) {
  if (segments < 3) throw Error("a sphere needs at least 3 segments");
  Mesh m;
  const int rings = segments, sectors = 2 * segments;
  for (int r = 0; r <= rings; ++r) {
    const float theta = glm::pi<float>() * static_cast<float>(r) / static_cast<float>(rings);
    for (int s = 0; s <= sectors; ++s) {
      const float phi = 2.0f * glm::pi<float>() * static_cast<float>(s) / static_cast<float>(sectors);
      glm::vec3 n{std::sin(theta) * std::cos(phi), std::cos(theta), -std::sin(theta) * std::sin(phi)};
      m.positions.push_back(center + radius * n);
      m.normals.push_back(n);
    }
  }
  const auto row = static_cast<std::uint32_t>(sectors + 1);
  for (int r = 0; r < rings; ++r)
    for (int s = 0; s < sectors; ++s) {
      const std::uint32_t a = r * row + s, b = a + row;
      if (r != 0) {
        m.indices.insert(m.indices.end(), {a, b, a + 1});
        m.materials.push_back(material);
      }
      if (r != rings - 1) {
        m.indices.insert(m.indices.end(), {a + 1, b, b + 1});
        m.materials.push_back(material);
      }
    }
  return m;
}

void append_mesh(Mesh& a, const Mesh& b) {
  if (a.positions.empty()) {
    a = b;
    return;
  }
  if (a.normals.empty() != b.normals.empty()) throw Error("cannot append a mesh with normals to one without");
  const auto base = static_cast<std::uint32_t>(a.positions.size());
  a.positions.insert(a.positions.end(), b.positions.begin(), b.positions.end());
  a.normals.insert(a.normals.end(), b.normals.begin(), b.normals.end());
  for (auto i : b.indices) a.indices.push_back(base + i);
  a.materials.insert(a.materials.end(), b.materials.begin(), b.materials.end());
}

ObjectId add_object(SceneDesc& scene, std::string name, Mesh mesh, const glm::mat4& transform) {
  scene.objects.push_back({std::move(name), std::move(mesh), transform});
  return static_cast<ObjectId>(scene.objects.size() - 1);
}

namespace {

SceneDesc demo_with_sphere(int sphere_segments) {
  SceneDesc s;
  Material floor_m{.name = "floor", .diffuse = {0.55f, 0.55f, 0.5f}, .specular = {0.1f, 0.1f, 0.1f}, .shininess = 20};
  Material paint{.name = "paint", .diffuse = {0.6f, 0.05f, 0.04f}, .specular = {0.5f, 0.5f, 0.5f}, .shininess = 80,
                 .reflectance = {0.12f, 0.12f, 0.12f}};
  Material tyre{.name = "tyre", .diffuse = {0.04f, 0.04f, 0.04f}, .specular = {0.1f, 0.1f, 0.1f}, .shininess = 10};
  Material chrome{.name = "chrome", .diffuse = {0.05f, 0.05f, 0.05f}, .specular = {0.8f, 0.8f, 0.8f},
                  .shininess = 200, .reflectance = {0.7f, 0.7f, 0.7f}};
  Material window_m{.name = "window_glass", .diffuse = {0.0f, 0.0f, 0.0f}, .specular = {0.6f, 0.6f, 0.6f},
                    .shininess = 300, .transmission = {0.8f, 0.85f, 0.9f}, .ior = 1.5f};
  Material mirror_m{.name = "mirror", .diffuse = {0.03f, 0.03f, 0.03f}, .reflectance = {0.85f, 0.85f, 0.85f}};
  Material glass_m{.name = "glass", .diffuse = {0.0f, 0.0f, 0.0f}, .specular = {0.8f, 0.8f, 0.8f}, .shininess = 400,
                   .transmission = {0.9f, 0.95f, 0.9f}, .ior = 1.5f};
  Material frame_m{.name = "frame", .diffuse = {0.2f, 0.2f, 0.22f}, .specular = {0.3f, 0.3f, 0.3f}, .shininess = 40};
  const MaterialId floor_id = s.add_material(floor_m), paint_id = s.add_material(paint),
                   tyre_id = s.add_material(tyre), chrome_id = s.add_material(chrome),
                   window_id = s.add_material(window_m), mirror_id = s.add_material(mirror_m),
                   glass_id = s.add_material(glass_m), frame_id = s.add_material(frame_m);

  add_object(s, "floor", quad_mesh({0, 0, 0}, {7, 0, 0}, {0, 0, -7}, floor_id));

  Mesh mirror = quad_mesh({0, 1.6f, -3.0f}, {3.2f, 0, 0}, {0, 1.4f, 0}, mirror_id);
  append_mesh(mirror, box_mesh({-3.35f, 0.0f, -3.15f}, {-3.2f, 3.1f, -3.0f}, frame_id));
  append_mesh(mirror, box_mesh({3.2f, 0.0f, -3.15f}, {3.35f, 3.1f, -3.0f}, frame_id));
  add_object(s, "mirror", std::move(mirror));

  add_object(s, "glass_ball", sphere_mesh({0, 0, 0}, 0.7f, sphere_segments, glass_id),
             glm::translate(glm::mat4(1.0f), {3.0f, 0.7f, 1.6f}));

  // The car: a body with cabin and wheels, a door (with its handle) and a window.
  Mesh body = box_mesh({-2.0f, 0.35f, -0.9f}, {2.0f, 1.1f, 0.9f}, paint_id);
  append_mesh(body, box_mesh({-1.1f, 1.1f, -0.8f}, {0.9f, 1.75f, 0.8f}, paint_id));
  for (float x : {-1.3f, 1.3f})
    for (float z : {-0.95f, 0.75f}) append_mesh(body, box_mesh({x - 0.35f, 0.0f, z}, {x + 0.35f, 0.7f, z + 0.2f}, tyre_id));
  const ObjectId body_id = add_object(s, "body", std::move(body));

  // The door is modelled about its hinge (its front edge), so a rotation about the
  // object's origin opens it.
  const glm::mat4 hinge = glm::translate(glm::mat4(1.0f), {0.7f, 0.4f, 0.9f});
  const ObjectId door_id = add_object(s, "door", box_mesh({-1.4f, 0.0f, 0.0f}, {0.0f, 0.68f, 0.06f}, paint_id), hinge);
  const ObjectId handle_id =
      add_object(s, "door_handle", box_mesh({-1.25f, 0.5f, 0.06f}, {-1.0f, 0.56f, 0.1f}, chrome_id), hinge);
  const ObjectId window_id_obj = add_object(
      s, "window", box_mesh({-0.5f, 0.0f, 0.0f}, {0.5f, 0.5f, 0.04f}, window_id), glm::translate(glm::mat4(1.0f), {-0.2f, 1.18f, 0.81f}));

  s.groups.push_back({"door", {door_id, handle_id}});
  s.groups.push_back({"car", {body_id, door_id, handle_id, window_id_obj}});

  s.lights.push_back({.name = "lamp", .type = Light::Type::Point, .position = {3.0f, 6.0f, 4.0f}, .intensity = {45.0f, 43.0f, 40.0f}});
  s.lights.push_back({.name = "sun", .type = Light::Type::Directional, .direction = {-0.4f, -1.0f, -0.3f},
                      .intensity = {0.45f, 0.45f, 0.5f}});
  s.camera = {.eye = {4.8f, 3.0f, 7.6f}, .target = {0.0f, 0.9f, 0.0f}, .up = {0, 1, 0}, .fov_deg = 45.0f};
  s.ambient = {0.06f, 0.06f, 0.07f};
  s.background = {0.35f, 0.45f, 0.6f};
  return s;
}

}  // namespace

SceneDesc demo_scene() { return demo_with_sphere(24); }

SceneDesc stress_scene() {
  SceneDesc s;
  const MaterialId floor = s.add_material({.name = "floor", .diffuse = {0.5f, 0.5f, 0.45f}, .specular = {0.2f, 0.2f, 0.2f},
                                           .shininess = 30, .reflectance = {0.1f, 0.1f, 0.1f}});
  const MaterialId mirror = s.add_material({.name = "mirror", .diffuse = {0.02f, 0.02f, 0.02f}, .reflectance = {0.9f, 0.9f, 0.9f}});
  const MaterialId glass = s.add_material({.name = "glass", .diffuse = {0.0f, 0.0f, 0.0f}, .specular = {0.5f, 0.5f, 0.5f},
                                           .shininess = 200, .transmission = {0.9f, 0.9f, 0.9f}, .ior = 1.5f});
  const MaterialId matte = s.add_material({.name = "matte", .diffuse = {0.3f, 0.5f, 0.7f}});
  const MaterialId red = s.add_material({.name = "red", .diffuse = {0.8f, 0.1f, 0.1f}, .specular = {0.4f, 0.4f, 0.4f},
                                         .shininess = 40, .reflectance = {0.2f, 0.2f, 0.2f}});
  const MaterialId glassy = s.add_material({.name = "glassy", .diffuse = {0.05f, 0.05f, 0.05f}, .transmission = {0.8f, 0.8f, 0.8f}, .ior = 1.33f});
  add_object(s, "floor", quad_mesh({0, 0, 0}, {6, 0, 0}, {0, 0, -6}, floor));
  add_object(s, "mirror", quad_mesh({0, 1.5f, -2.5f}, {2.5f, 0, 0}, {0, 1.5f, 0}, mirror));
  add_object(s, "slab", box_mesh({1.2f, 0.0f, 0.8f}, {2.6f, 1.6f, 1.0f}, glass));
  add_object(s, "shade", box_mesh({-2.2f, 2.0f, -0.6f}, {-1.2f, 2.1f, 0.4f}, matte));
  add_object(s, "probe", box_mesh({-0.3f, 0.0f, -0.3f}, {0.3f, 0.6f, 0.3f}, red), glm::translate(glm::mat4(1.0f), {-0.4f, 0.3f, -0.6f}));
  add_object(s, "ball", sphere_mesh({0, 0, 0}, 0.35f, 12, glassy), glm::translate(glm::mat4(1.0f), {0.8f, 0.6f, -0.2f}));
  s.lights.push_back({.name = "lamp", .type = Light::Type::Point, .position = {-1.5f, 4.0f, 1.0f}, .intensity = {25.0f, 25.0f, 25.0f}});
  s.lights.push_back({.name = "sun", .type = Light::Type::Directional, .direction = {0.3f, -1.0f, -0.4f}, .intensity = {0.5f, 0.5f, 0.45f}});
  s.camera = {.eye = {0.5f, 2.0f, 4.5f}, .target = {0.0f, 0.8f, -0.5f}, .up = {0, 1, 0}, .fov_deg = 55.0f};
  s.ambient = {0.05f, 0.05f, 0.05f};
  s.background = {0.3f, 0.4f, 0.55f};
  return s;
}

SceneDesc mirrors_scene() {
  SceneDesc s;
  const MaterialId floor = s.add_material({.name = "mirror floor", .diffuse = {0.05f, 0.05f, 0.06f}, .specular = {0.3f, 0.3f, 0.3f},
                                           .shininess = 80, .reflectance = {0.75f, 0.75f, 0.75f}});
  const MaterialId mirror = s.add_material({.name = "mirror", .diffuse = {0.02f, 0.02f, 0.02f}, .reflectance = {0.9f, 0.9f, 0.9f}});
  const MaterialId glass = s.add_material({.name = "glass", .diffuse = {0.0f, 0.0f, 0.0f}, .specular = {0.6f, 0.6f, 0.6f},
                                           .shininess = 200, .transmission = {0.9f, 0.9f, 0.9f}, .ior = 1.5f});
  const MaterialId wall = s.add_material({.name = "wall", .diffuse = {0.7f, 0.65f, 0.55f}});
  const MaterialId red = s.add_material({.name = "red", .diffuse = {0.8f, 0.1f, 0.1f}, .specular = {0.4f, 0.4f, 0.4f}, .shininess = 40});
  const MaterialId green = s.add_material({.name = "green", .diffuse = {0.1f, 0.6f, 0.2f}});
  const MaterialId blue = s.add_material({.name = "blue", .diffuse = {0.15f, 0.25f, 0.8f}, .specular = {0.3f, 0.3f, 0.3f}, .shininess = 20});
  add_object(s, "floor", quad_mesh({0, 0, 0}, {4, 0, 0}, {0, 0, -4}, floor));
  add_object(s, "mirror", quad_mesh({0, 1.5f, -3.0f}, {3.0f, 0, 0}, {0, 1.5f, 0}, mirror));
  add_object(s, "back", quad_mesh({-3.9f, 1.5f, 0.0f}, {0, 0, -4}, {0, 1.5f, 0}, wall));
  add_object(s, "pillar", box_mesh({1.8f, 0.0f, -1.8f}, {2.4f, 2.2f, -1.2f}, green));
  add_object(s, "crate", box_mesh({-2.2f, 0.0f, 0.6f}, {-1.4f, 0.8f, 1.4f}, blue));
  add_object(s, "sphere", sphere_mesh({0, 0, 0}, 0.5f, 24, glass), glm::translate(glm::mat4(1.0f), {0.9f, 0.5f, 0.2f}));
  add_object(s, "probe", box_mesh({-0.3f, 0.0f, -0.3f}, {0.3f, 0.6f, 0.3f}, red), glm::translate(glm::mat4(1.0f), {-0.6f, 0.0f, -0.8f}));
  s.lights.push_back({.name = "lamp", .type = Light::Type::Point, .position = {-1.0f, 4.0f, 2.0f}, .intensity = {22.0f, 22.0f, 22.0f}});
  s.lights.push_back({.name = "sun", .type = Light::Type::Directional, .direction = {0.4f, -1.0f, -0.3f}, .intensity = {0.5f, 0.5f, 0.45f}});
  s.camera = {.eye = {0.8f, 1.8f, 5.0f}, .target = {0.0f, 0.7f, -0.8f}, .up = {0, 1, 0}, .fov_deg = 50.0f};
  s.ambient = {0.05f, 0.05f, 0.05f};
  s.background = {0.3f, 0.4f, 0.55f};
  return s;
}

SceneDesc demo_scene_heavy(int triangles) {
  // A sphere of n segments has about 4 n^2 triangles.
  const int n = std::max(3, static_cast<int>(std::sqrt(static_cast<double>(triangles) / 4.0)));
  return demo_with_sphere(n);
}

void add_checker_textures(SceneDesc& s, const std::vector<std::string>& names, int texels) {
  std::vector<std::uint8_t> rgb;
  for (int y = 0; y < texels; ++y)
    for (int x = 0; x < texels; ++x)
      rgb.insert(rgb.end(), {static_cast<std::uint8_t>((x / 4 + y / 4) % 2 ? 230 : 40),
                             static_cast<std::uint8_t>(255 * x / texels), static_cast<std::uint8_t>(255 * y / texels)});
  const int image = static_cast<int>(s.textures.size());
  s.textures.push_back(make_texture(texels, texels, 3, rgb, "checker", true));
  // And a normal map of waves along u and v.
  std::vector<std::uint8_t> waves;
  for (int y = 0; y < texels; ++y)
    for (int x = 0; x < texels; ++x) {
      const float a = 0.5f * std::sin(0.7f * static_cast<float>(x)), b = 0.5f * std::cos(0.5f * static_cast<float>(y));
      const glm::vec3 n = glm::normalize(glm::vec3(a, b, 1.0f));
      for (int c = 0; c < 3; ++c) waves.push_back(static_cast<std::uint8_t>(std::lround((n[c] * 0.5f + 0.5f) * 255.0f)));
    }
  const int normals = static_cast<int>(s.textures.size());
  s.textures.push_back(make_texture(texels, texels, 3, waves, "waves", false));
  for (const std::string& name : names)
    for (ObjectId id : s.resolve(name)) {
      Mesh& m = s.objects[id].mesh;
      m.uv0.clear();
      m.colors.clear();
      for (const glm::vec3& p : m.positions) {
        m.uv0.push_back({0.7f * p.x, 0.7f * p.z + 0.3f * p.y});
        m.colors.push_back(glm::vec3(0.6f) + 0.4f * glm::abs(glm::sin(p)));
      }
      for (MaterialId mat : m.materials) {
        s.materials[mat].base_color_texture.image = image;
        s.materials[mat].emissive_texture = {.image = image, .wrap_s = Wrap::Mirror, .scale = {2.0f, 2.0f}};
        s.materials[mat].emission = glm::max(s.materials[mat].emission, glm::vec3(0.02f));
        s.materials[mat].normal_texture.image = normals;
      }
    }
}

void add_checker_cutouts(SceneDesc& s, const std::vector<std::string>& names, int cells, AlphaMode mode) {
  const std::uint8_t odd = mode == AlphaMode::Blend ? 64 : 0;
  std::vector<std::uint8_t> grey_alpha;
  for (int y = 0; y < cells; ++y)
    for (int x = 0; x < cells; ++x) grey_alpha.insert(grey_alpha.end(), {255, (x + y) % 2 ? odd : std::uint8_t{255}});
  const int image = static_cast<int>(s.textures.size());
  s.textures.push_back(make_texture(cells, cells, 2, grey_alpha, "cutouts", true));
  for (const std::string& name : names)
    for (ObjectId id : s.resolve(name))
      for (MaterialId mat : s.objects[id].mesh.materials) {
        s.materials[mat].alpha_mode = mode;
        s.materials[mat].base_color_texture.image = image;
      }
}

namespace {
const std::string kBuiltinScenes[] = {"demo", "stress", "mirrors"};
}  // namespace

bool is_builtin_scene(const std::string& name) {
  return std::find(std::begin(kBuiltinScenes), std::end(kBuiltinScenes), name) != std::end(kBuiltinScenes);
}

SceneDesc builtin_scene(const std::string& name) {
  if (name == "demo") return demo_scene();
  if (name == "stress") return stress_scene();
  if (name == "mirrors") return mirrors_scene();
  throw Error("no built-in scene named '" + name + "'" + did_you_mean(name, kBuiltinScenes));
}

SceneDesc load_scene(const std::string& name_or_path, const Look& look) {
  if (!is_builtin_scene(name_or_path)) {
    // Neither a built-in name nor a path that exists: say both, and the nearest name.
    std::error_code ec;
    if (std::filesystem::status(name_or_path, ec).type() == std::filesystem::file_type::not_found)
      throw Error(one_line(name_or_path + ": no such file, nor a built-in scene (demo, stress, mirrors)" +
                           did_you_mean(name_or_path, kBuiltinScenes)));
  }
  SceneDesc scene = is_builtin_scene(name_or_path) ? builtin_scene(name_or_path) : load_scene_file(name_or_path);
  apply_look(scene, look);
  scene.validate();
  return scene;
}

}  // namespace splitray
