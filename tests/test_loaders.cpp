// Scene files: glTF and OBJ loading, the glTF writer's round trip, and one test per kind
// of broken file (each must fail with one line naming the file and the problem).

#include <gtest/gtest.h>
#include <meshoptimizer.h>
#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <glm/glm.hpp>
#include <glm/gtc/matrix_transform.hpp>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/scene_builders.h"
#include "core/scene_desc.h"
#include "core/scene_io.h"
#include "core/scene_look.h"
#include "tests/test_util.h"

namespace splitray {
namespace {

using nlohmann::json;
using test::TempDir;
using test::write_text;

// ---------------------------------------------------------------------------------------
// Helpers

using test::data_uri;

// Little-endian binary buffer built piece by piece; each piece starts 4-byte aligned.
struct Bin {
  std::vector<unsigned char> bytes;

  template <class T>
  std::size_t put(std::initializer_list<T> values) {
    while (bytes.size() % 4) bytes.push_back(0);
    const std::size_t offset = bytes.size();
    for (T v : values) {
      unsigned char b[sizeof(T)];
      std::memcpy(b, &v, sizeof(T));
      bytes.insert(bytes.end(), b, b + sizeof(T));
    }
    return offset;
  }
};

// Expects load_scene_file(path) to fail with one line "PATH: ..." that contains `keyword`.
void expect_load_error(const std::string& path, const std::string& keyword) {
  try {
    load_scene_file(path);
    ADD_FAILURE() << "no error loading " << path;
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_EQ(msg.rfind(path + ": ", 0), 0u) << "message does not start with the path: " << msg;
    EXPECT_NE(msg.find(keyword), std::string::npos) << "message lacks '" << keyword << "': " << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << "message is not one line: " << msg;
    EXPECT_EQ(msg.find('\r'), std::string::npos) << "message is not one line: " << msg;
  }
}

void expect_vec3_near(const glm::vec3& a, const glm::vec3& b, float tol, const std::string& what) {
  EXPECT_NEAR(a.x, b.x, tol) << what;
  EXPECT_NEAR(a.y, b.y, tol) << what;
  EXPECT_NEAR(a.z, b.z, tol) << what;
}

void expect_mat4_near(const glm::mat4& a, const glm::mat4& b, float tol, const std::string& what) {
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r) EXPECT_NEAR(a[c][r], b[c][r], tol) << what << " [" << c << "][" << r << "]";
}

std::vector<std::string> object_names(const SceneDesc& s) {
  std::vector<std::string> names;
  for (const auto& o : s.objects) names.push_back(o.name);
  return names;
}

std::set<std::string> names_of(const SceneDesc& s, const std::vector<ObjectId>& ids) {
  std::set<std::string> names;
  for (ObjectId id : ids) names.insert(s.objects.at(id).name);
  return names;
}

// A small valid glTF: one triangle, u16 indices, one node "tri". Tests break it.
struct TriangleGltf {
  Bin bin;
  json doc;

  TriangleGltf(std::initializer_list<float> positions = {0, 0, 0, 1, 0, 0, 0, 1, 0},
               std::initializer_list<std::uint16_t> indices = {0, 1, 2}) {
    const std::size_t pos = bin.put<float>(positions);
    const std::size_t pos_len = positions.size() * sizeof(float);
    const std::size_t ind = bin.put<std::uint16_t>(indices);
    const std::size_t ind_len = indices.size() * sizeof(std::uint16_t);
    doc = {
        {"asset", {{"version", "2.0"}}},
        {"scene", 0},
        {"scenes", json::array({{{"nodes", {0}}}})},
        {"nodes", json::array({{{"name", "tri"}, {"mesh", 0}}})},
        {"meshes",
         json::array({{{"primitives", json::array({{{"attributes", {{"POSITION", 0}}}, {"indices", 1}}})}}})},
        {"accessors",
         json::array(
             {{{"bufferView", 0}, {"componentType", 5126}, {"count", positions.size() / 3}, {"type", "VEC3"}},
              {{"bufferView", 1}, {"componentType", 5123}, {"count", indices.size()}, {"type", "SCALAR"}}})},
        {"bufferViews", json::array({{{"buffer", 0}, {"byteOffset", pos}, {"byteLength", pos_len}},
                                     {{"buffer", 0}, {"byteOffset", ind}, {"byteLength", ind_len}}})},
    };
    set_buffer();
  }
  void set_buffer() {
    doc["buffers"] = json::array({{{"byteLength", bin.bytes.size()}, {"uri", data_uri(bin.bytes)}}});
  }
  std::string write(const TempDir& dir, const std::string& name = "scene.gltf") const {
    const std::string path = dir.file(name);
    write_text(path, doc.dump(2));
    return path;
  }
};

// ---------------------------------------------------------------------------------------
// Good glTF

// A hand-written glTF with a hierarchy, both transform kinds, an unnamed and a duplicate
// name, all primitive modes, KHR_lights_punctual, a camera and the material mapping.
TEST(GltfLoader, HierarchyLightsCameraAndMaterials) {
  TempDir dir;
  Bin bin;
  const std::size_t tri_pos = bin.put<float>({0, 0, 0, 1, 0, 0, 0, 1, 0});
  const std::size_t tri_nrm = bin.put<float>({0, 0, 1, 0, 0, 1, 0, 0, 1});
  const std::size_t tri_ind = bin.put<std::uint16_t>({0, 1, 2});
  const std::size_t strip_pos = bin.put<float>({0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0});
  const std::size_t fan_ind = bin.put<std::uint8_t>({0, 1, 3, 2});
  const std::size_t strip_ind = bin.put<std::uint32_t>({0, 1, 2, 3});

  const double s45 = std::sqrt(0.5);
  json doc = {
      {"asset", {{"version", "2.0"}, {"generator", "hand"}}},
      {"extensionsUsed",
       {"KHR_lights_punctual", "KHR_materials_transmission", "KHR_materials_ior",
        "KHR_materials_emissive_strength"}},
      {"extensionsRequired", {"KHR_materials_transmission"}},
      {"scene", 0},
      {"scenes",
       json::array({{{"name", "main"},
                     {"nodes", {0, 2, 3, 6, 7, 9}},
                     {"extras", {{"splitray", {{"ambient", {0.1, 0.2, 0.3}}, {"background", 0.5}}}}}}})},
      {"nodes",
       json::array({
           // 0: door: TRS, with the handle below it
           {{"name", "door"},
            {"mesh", 0},
            {"translation", {1, 2, 3}},
            {"rotation", {0, s45, 0, s45}},
            {"scale", {2, 2, 2}},
            {"children", {1}}},
           // 1: handle: a matrix (column-major translation by 0.5 along x)
           {{"name", "handle"}, {"mesh", 1}, {"matrix", {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0.5, 0, 0, 1}}},
           // 2: unnamed
           {{"mesh", 2}, {"translation", {0, 0, -5}}},
           // 3: a named empty node holding a second "door" and a light
           {{"name", "rig"}, {"children", {4, 5}}},
           {{"name", "door"}, {"mesh", 0}},
           {{"name", "lamp"},
            {"translation", {0, 10, 0}},
            {"extensions", {{"KHR_lights_punctual", {{"light", 0}}}}}},
           // 6: the sun, turned -90 degrees about x: it shines down
           {{"name", "sun"},
            {"rotation", {-s45, 0, 0, s45}},
            {"extensions", {{"KHR_lights_punctual", {{"light", 1}}}}}},
           {{"name", "cam"}, {"camera", 0}, {"translation", {0, 1, 10}}},
           // 8: not in the scene
           {{"name", "unused"}, {"mesh", 0}},
           {{"name", "special"}, {"mesh", 3}},
       })},
      {"meshes",
       json::array({
           {{"name", "tri"},
            {"primitives",
             json::array(
                 {{{"attributes", {{"POSITION", 0}, {"NORMAL", 1}}}, {"indices", 2}, {"material", 0}}})}},
           {{"name", "strip"},
            {"primitives", json::array({{{"attributes", {{"POSITION", 3}}}, {"mode", 5}, {"material", 1}}})}},
           {{"name", "mixed"},
            {"primitives",
             json::array(
                 {{{"attributes", {{"POSITION", 0}, {"NORMAL", 1}}}, {"indices", 2}, {"material", 2}},
                  {{"attributes", {{"POSITION", 3}}}, {"mode", 6}, {"indices", 4}},
                  {{"attributes", {{"POSITION", 3}}}, {"mode", 1}},
                  {{"attributes", {{"POSITION", 3}}}, {"mode", 5}, {"indices", 5}, {"material", 2}}})}},
           {{"name", "special"},
            {"primitives", json::array({{{"attributes", {{"POSITION", 0}}}, {"material", 3}}})}},
       })},
      {"materials",
       json::array({
           {{"name", "red"},
            {"pbrMetallicRoughness",
             {{"baseColorFactor", {1, 0, 0, 1}}, {"metallicFactor", 0}, {"roughnessFactor", 0.5}}}},
           {{"name", "glass"},
            {"pbrMetallicRoughness",
             {{"baseColorFactor", {0.9, 0.9, 1.0, 1}}, {"metallicFactor", 0}, {"roughnessFactor", 0}}},
            {"extensions",
             {{"KHR_materials_transmission", {{"transmissionFactor", 1.0}}},
              {"KHR_materials_ior", {{"ior", 1.45}}}}}},
           {{"name", "chrome"},
            {"pbrMetallicRoughness",
             {{"baseColorFactor", {0.8, 0.8, 0.8, 1}}, {"metallicFactor", 1}, {"roughnessFactor", 0.05}}},
            {"emissiveFactor", {0.1, 0.2, 0.3}},
            {"extensions", {{"KHR_materials_emissive_strength", {{"emissiveStrength", 2}}}}}},
           {{"name", "exact"},
            {"extras",
             {{"splitray",
               {{"diffuse", {0.1, 0.2, 0.3}},
                {"specular", 0.5},
                {"shininess", 64},
                {"reflectance", {0.25, 0.25, 0.25}},
                {"transmission", 0},
                {"ior", 1.33},
                {"emission", {0, 0, 0}}}}}}},
       })},
      {"cameras", json::array({{{"type", "perspective"},
                                {"perspective", {{"yfov", 0.5}, {"znear", 0.1}, {"aspectRatio", 1.5}}}}})},
      {"extensions",
       {{"KHR_lights_punctual",
         {{"lights",
           json::array({{{"name", "bulb"}, {"type", "point"}, {"color", {1, 0.5, 0.25}}, {"intensity", 10}},
                        {{"type", "directional"}, {"intensity", 2}}})}}}}},
      {"accessors", json::array({
                        {{"bufferView", 0}, {"componentType", 5126}, {"count", 3}, {"type", "VEC3"}},
                        {{"bufferView", 1}, {"componentType", 5126}, {"count", 3}, {"type", "VEC3"}},
                        {{"bufferView", 2}, {"componentType", 5123}, {"count", 3}, {"type", "SCALAR"}},
                        {{"bufferView", 3}, {"componentType", 5126}, {"count", 4}, {"type", "VEC3"}},
                        {{"bufferView", 4}, {"componentType", 5121}, {"count", 4}, {"type", "SCALAR"}},
                        {{"bufferView", 5}, {"componentType", 5125}, {"count", 4}, {"type", "SCALAR"}},
                    })},
      {"bufferViews", json::array({
                          {{"buffer", 0}, {"byteOffset", tri_pos}, {"byteLength", 36}},
                          {{"buffer", 0}, {"byteOffset", tri_nrm}, {"byteLength", 36}},
                          {{"buffer", 0}, {"byteOffset", tri_ind}, {"byteLength", 6}},
                          {{"buffer", 0}, {"byteOffset", strip_pos}, {"byteLength", 48}},
                          {{"buffer", 0}, {"byteOffset", fan_ind}, {"byteLength", 4}},
                          {{"buffer", 0}, {"byteOffset", strip_ind}, {"byteLength", 16}},
                      })},
      {"buffers", json::array({{{"byteLength", bin.bytes.size()}, {"uri", data_uri(bin.bytes)}}})},
  };
  const std::string path = dir.file("door.gltf");
  write_text(path, doc.dump(2));
  const SceneDesc s = load_scene_file(path);

  // Objects in node order; the unnamed node takes its mesh's name, the second "door" gets
  // a suffix, the node outside the scene is left out.
  EXPECT_EQ(object_names(s), (std::vector<std::string>{"door", "handle", "mixed", "door.1", "special"}));

  // Groups: "door" selects the door and its handle; "rig" its one mesh node.
  EXPECT_EQ(names_of(s, s.resolve("door")), (std::set<std::string>{"door", "handle"}));
  EXPECT_EQ(names_of(s, s.resolve("rig")), (std::set<std::string>{"door.1"}));
  EXPECT_EQ(names_of(s, s.resolve("handle")), (std::set<std::string>{"handle"}));
  EXPECT_EQ(s.groups.size(), 2u);

  // World transforms.
  const glm::mat4 door_world = glm::translate(glm::mat4(1.0f), {1, 2, 3}) *
                               glm::rotate(glm::mat4(1.0f), glm::radians(90.0f), {0, 1, 0}) *
                               glm::scale(glm::mat4(1.0f), glm::vec3(2.0f));
  expect_mat4_near(s.objects[0].transform, door_world, 1e-6f, "door");
  expect_vec3_near(glm::vec3(s.objects[0].transform * glm::vec4(1, 0, 0, 1)), {1, 2, 1}, 1e-5f,
                   "door x axis");
  expect_mat4_near(s.objects[1].transform, door_world * glm::translate(glm::mat4(1.0f), {0.5f, 0, 0}), 1e-6f,
                   "handle");
  expect_vec3_near(glm::vec3(s.objects[1].transform * glm::vec4(0, 0, 0, 1)), {1, 2, 2}, 1e-5f,
                   "handle origin");
  expect_mat4_near(s.objects[2].transform, glm::translate(glm::mat4(1.0f), {0, 0, -5}), 0.0f, "node2");
  expect_mat4_near(s.objects[3].transform, glm::mat4(1.0f), 0.0f, "door.1");

  // Meshes: the door's triangle with normals; the strip; the merged primitives.
  const Mesh& tri = s.objects[0].mesh;
  EXPECT_EQ(tri.positions.size(), 3u);
  EXPECT_EQ(tri.normals.size(), 3u);
  EXPECT_EQ(tri.indices, (std::vector<std::uint32_t>{0, 1, 2}));
  EXPECT_EQ(tri.materials, (std::vector<MaterialId>{0}));
  const Mesh& strip = s.objects[1].mesh;
  EXPECT_EQ(strip.indices, (std::vector<std::uint32_t>{0, 1, 2, 1, 3, 2}));
  EXPECT_TRUE(strip.normals.empty());
  // mixed: triangle (3 vertices, normals) + fan and strip over the 4-vertex accessor,
  // which both share; a line primitive skipped; normals dropped since some lack them.
  const Mesh& mixed = s.objects[2].mesh;
  EXPECT_EQ(mixed.positions.size(), 7u);
  EXPECT_TRUE(mixed.normals.empty());
  EXPECT_EQ(mixed.indices,
            (std::vector<std::uint32_t>{0, 1, 2, /*fan*/ 4, 6, 3, 6, 5, 3, /*strip*/ 3, 4, 5, 4, 6, 5}));
  ASSERT_EQ(s.materials.size(), 5u);
  EXPECT_EQ(s.materials[4].name, "default");
  EXPECT_EQ(mixed.materials, (std::vector<MaterialId>{2, 4, 4, 2, 2}));
  EXPECT_EQ(s.objects[4].mesh.indices, (std::vector<std::uint32_t>{0, 1, 2}));  // no indices: sequential

  // Materials: the documented PBR mapping.
  const Material& red = s.materials[0];
  EXPECT_EQ(red.name, "red");
  expect_vec3_near(red.diffuse, {1, 0, 0}, 1e-6f, "red diffuse");
  expect_vec3_near(red.specular, glm::vec3(0.02f), 1e-6f, "red specular");
  EXPECT_NEAR(red.shininess, 30.0f, 1e-3f);
  expect_vec3_near(red.reflectance, glm::vec3(0), 0, "red reflectance");
  expect_vec3_near(red.transmission, glm::vec3(0), 0, "red transmission");
  EXPECT_FLOAT_EQ(red.ior, 1.5f);
  const Material& glass = s.materials[1];
  expect_vec3_near(glass.diffuse, glm::vec3(0), 1e-6f, "glass diffuse");
  // KHR_materials_ior: a dielectric's F0 is that of its ior, ((1.45 - 1) / (1.45 + 1))^2.
  expect_vec3_near(glass.specular, glm::vec3(0.45f * 0.45f / (2.45f * 2.45f)), 1e-6f, "glass specular");
  EXPECT_FLOAT_EQ(glass.shininess, 10000.0f);
  expect_vec3_near(glass.reflectance, glm::vec3(0), 0, "glass reflectance (not metal)");
  expect_vec3_near(glass.transmission, {0.9f, 0.9f, 1.0f}, 1e-6f, "glass transmission");
  EXPECT_FLOAT_EQ(glass.ior, 1.45f);
  const Material& chrome = s.materials[2];
  expect_vec3_near(chrome.diffuse, glm::vec3(0), 1e-6f, "chrome diffuse");
  expect_vec3_near(chrome.specular, glm::vec3(0.8f * 0.95f), 1e-6f, "chrome specular");
  expect_vec3_near(chrome.reflectance, glm::vec3(0.8f * 0.5f), 1e-6f, "chrome reflectance");
  EXPECT_FLOAT_EQ(chrome.shininess, 10000.0f);
  expect_vec3_near(chrome.emission, {0.2f, 0.4f, 0.6f}, 1e-6f, "chrome emission");
  const Material& exact = s.materials[3];
  EXPECT_EQ(exact.diffuse, glm::vec3(0.1f, 0.2f, 0.3f));
  EXPECT_EQ(exact.specular, glm::vec3(0.5f));
  EXPECT_EQ(exact.shininess, 64.0f);
  EXPECT_EQ(exact.reflectance, glm::vec3(0.25f));
  EXPECT_EQ(exact.transmission, glm::vec3(0.0f));
  EXPECT_EQ(exact.ior, 1.33f);

  // Lights.
  ASSERT_EQ(s.lights.size(), 2u);
  EXPECT_EQ(s.lights[0].name, "bulb");
  EXPECT_EQ(s.lights[0].type, Light::Type::Point);
  expect_vec3_near(s.lights[0].position, {0, 10, 0}, 1e-6f, "bulb position");
  expect_vec3_near(s.lights[0].intensity, {10, 5, 2.5f}, 1e-6f, "bulb intensity");
  EXPECT_EQ(s.lights[1].name, "sun");
  EXPECT_EQ(s.lights[1].type, Light::Type::Directional);
  expect_vec3_near(s.lights[1].direction, {0, -1, 0}, 1e-6f, "sun direction");
  expect_vec3_near(s.lights[1].intensity, glm::vec3(2), 1e-6f, "sun intensity");

  // Camera.
  expect_vec3_near(s.camera.eye, {0, 1, 10}, 1e-6f, "eye");
  expect_vec3_near(s.camera.target, {0, 1, 9}, 1e-6f, "target");
  expect_vec3_near(s.camera.up, {0, 1, 0}, 1e-6f, "up");
  EXPECT_NEAR(s.camera.fov_deg, 0.5f * 180.0f / 3.14159265f, 1e-4f);

  // Scene extras.
  EXPECT_EQ(s.ambient, glm::vec3(0.1f, 0.2f, 0.3f));
  EXPECT_EQ(s.background, glm::vec3(0.5f));
}

// A .glb with its buffer in the BIN chunk and no camera: the default camera frames it.
TEST(GltfLoader, GlbWithDefaultCamera) {
  TempDir dir;
  TriangleGltf g;
  g.doc["buffers"] = json::array({{{"byteLength", g.bin.bytes.size()}}});
  const std::vector<unsigned char> glb = test::make_glb(g.doc.dump(), g.bin.bytes);
  const std::string path = dir.file("tri.glb");
  write_text(path, std::string(glb.begin(), glb.end()));
  const SceneDesc s = load_scene_file(path);
  ASSERT_EQ(s.objects.size(), 1u);
  EXPECT_EQ(s.objects[0].name, "tri");
  ASSERT_EQ(s.materials.size(), 1u);
  EXPECT_EQ(s.materials[0].name, "default");
  EXPECT_FALSE(s.camera_given);
  EXPECT_FALSE(s.background_given);
  EXPECT_TRUE(s.lights.empty());
  // Opened as a user opens it: framed from the three-quarter view, lit by the rig.
  const SceneDesc opened = load_scene(path);
  const Camera want = frame_view(s.bounds(), UpAxis::Y, ViewPreset::Iso, 16.0f / 9.0f);
  expect_vec3_near(opened.camera.target, want.target, 1e-6f, "target");
  expect_vec3_near(opened.camera.eye, want.eye, 1e-6f, "eye");
  // Looking at the triangle: its centre is near the middle of the image.
  EXPECT_LT(glm::length(opened.camera.target - glm::vec3(0.5f, 0.5f, 0.0f)), 0.2f);
  EXPECT_FLOAT_EQ(opened.camera.fov_deg, kFramingFovDeg);
  EXPECT_EQ(opened.lighting, "rig");
  EXPECT_EQ(opened.lights.size(), 3u);
  EXPECT_TRUE(opened.sky.has_value());
}

// ---------------------------------------------------------------------------------------
// Good OBJ

TEST(ObjLoader, GroupsAndMtlMapping) {
  TempDir dir;
  write_text(dir.file("things.mtl"),
             "newmtl shiny\nKd 0.1 0.2 0.3\nKs 0.9 0.8 0.7\nNs 5000\nillum 3\n"
             "newmtl clear\nKd 0 0 0\nKs 1 1 1\nNs 200000\nTf 0.8 0.9 1.0\nillum 7\n"
             "newmtl bottle\nKd 0.2 0.2 0.2\nd 0.5\nNi 1.33\nillum 4\n"
             "newmtl fog\nKd 1 1 1\nd 0.25\nKe 0.5 0.5 0\nillum 2\n");
  const std::string path = dir.file("things.obj");
  write_text(path,
             "# test\nmtllib things.mtl\n"
             "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\n"
             "f 1 2 3\n"  // before any group: "shape0", default material
             "g mirror\nusemtl shiny\nf 1//1 2//1 3//1 4//1\n"  // a quad with normals
             "g glass\nusemtl clear\nf 1 2 3\nf 1 3 -1\n"       // a relative index
             "usemtl bottle\nf 2 3 4\n"
             "g mirror\nusemtl fog\nf 4 3 2\n");  // a second "mirror"
  const SceneDesc s = load_scene_file(path);
  EXPECT_EQ(object_names(s), (std::vector<std::string>{"shape0", "mirror", "glass", "mirror.1"}));

  ASSERT_EQ(s.materials.size(), 5u);
  const Material& shiny = s.materials[0];
  EXPECT_EQ(shiny.name, "shiny");
  expect_vec3_near(shiny.diffuse, {0.1f, 0.2f, 0.3f}, 1e-6f, "shiny diffuse");
  expect_vec3_near(shiny.specular, {0.9f, 0.8f, 0.7f}, 1e-6f, "shiny specular");
  EXPECT_FLOAT_EQ(shiny.shininess, 5000.0f);
  expect_vec3_near(shiny.reflectance, {0.9f, 0.8f, 0.7f}, 1e-6f, "illum 3 mirrors Ks");
  expect_vec3_near(shiny.transmission, glm::vec3(0), 0, "shiny transmission");
  EXPECT_FLOAT_EQ(shiny.ior, 1.5f);
  const Material& clear = s.materials[1];
  expect_vec3_near(clear.transmission, {0.8f, 0.9f, 1.0f}, 1e-6f, "illum 7, opaque: Tf");
  expect_vec3_near(clear.reflectance, glm::vec3(0), 0, "glass has no mirror term");
  EXPECT_FLOAT_EQ(clear.shininess, 10000.0f);
  const Material& bottle = s.materials[2];
  expect_vec3_near(bottle.transmission, glm::vec3(0.5f), 1e-6f, "illum 4, d 0.5");
  EXPECT_FLOAT_EQ(bottle.ior, 1.33f);
  const Material& fog = s.materials[3];
  EXPECT_EQ(fog.alpha_mode, AlphaMode::Blend) << "dissolve blends, unbent";
  EXPECT_FLOAT_EQ(fog.alpha, 0.25f);
  expect_vec3_near(fog.transmission, glm::vec3(0), 0, "dissolve: no refraction");
  expect_vec3_near(fog.diffuse, glm::vec3(1.0f), 1e-6f, "dissolve: Kd, covering d of the light");
  expect_vec3_near(fog.emission, {0.5f, 0.5f, 0}, 1e-6f, "Ke");
  EXPECT_EQ(s.materials[4].name, "default");

  const Mesh& plain = s.objects[0].mesh;
  EXPECT_EQ(plain.materials, (std::vector<MaterialId>{4}));
  const Mesh& mirror = s.objects[1].mesh;
  EXPECT_EQ(mirror.triangle_count(), 2u);
  EXPECT_EQ(mirror.positions.size(), 4u);
  EXPECT_EQ(mirror.normals.size(), 4u);
  EXPECT_EQ(mirror.materials, (std::vector<MaterialId>{0, 0}));
  const Mesh& glass = s.objects[2].mesh;
  EXPECT_EQ(glass.triangle_count(), 3u);
  EXPECT_TRUE(glass.normals.empty());
  EXPECT_EQ(glass.materials, (std::vector<MaterialId>{1, 1, 2}));
  // The relative index -1 is the last vertex.
  EXPECT_EQ(glass.positions[glass.indices[5]], glm::vec3(0, 1, 0));
  EXPECT_EQ(s.objects[3].mesh.materials, (std::vector<MaterialId>{3}));
  for (const auto& o : s.objects) EXPECT_EQ(o.transform, glm::mat4(1.0f));
  EXPECT_TRUE(s.groups.empty());
}

TEST(ObjLoader, MissingMtlGivesDefaultMaterial) {
  TempDir dir;
  const std::string path = dir.file("lonely.obj");
  write_text(path, "mtllib nothere.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl red\nf 1 2 3\n");
  const SceneDesc s = load_scene_file(path);
  ASSERT_EQ(s.materials.size(), 1u);
  EXPECT_EQ(s.materials[0].name, "default");
}

// ---------------------------------------------------------------------------------------
// Round trip through the writer

void expect_same_scene(const SceneDesc& a, const SceneDesc& b) {
  ASSERT_EQ(object_names(b), object_names(a));
  for (std::size_t i = 0; i < a.objects.size(); ++i) {
    EXPECT_TRUE(b.objects[i].mesh == a.objects[i].mesh) << "mesh of " << a.objects[i].name;
    expect_mat4_near(b.objects[i].transform, a.objects[i].transform, 1e-6f,
                     "transform of " + a.objects[i].name);
  }
  ASSERT_EQ(b.materials.size(), a.materials.size());
  for (std::size_t i = 0; i < a.materials.size(); ++i)
    EXPECT_TRUE(b.materials[i] == a.materials[i]) << "material " << a.materials[i].name;
  ASSERT_EQ(b.lights.size(), a.lights.size());
  for (std::size_t i = 0; i < a.lights.size(); ++i) {
    const Light &la = a.lights[i], &lb = b.lights[i];
    EXPECT_EQ(lb.name, la.name);
    EXPECT_EQ(lb.type, la.type);
    EXPECT_EQ(lb.intensity, la.intensity) << la.name;
    if (la.type == Light::Type::Point)
      EXPECT_EQ(lb.position, la.position) << la.name;
    else
      expect_vec3_near(lb.direction, la.direction, 1e-6f, "direction of " + la.name);
  }
  expect_vec3_near(b.camera.eye, a.camera.eye, 1e-5f, "eye");
  expect_vec3_near(b.camera.target, a.camera.target, 1e-5f, "target");
  expect_vec3_near(b.camera.up, a.camera.up, 1e-5f, "up");
  EXPECT_NEAR(b.camera.fov_deg, a.camera.fov_deg, 1e-5f);
  EXPECT_EQ(b.ambient, a.ambient);
  EXPECT_EQ(b.background, a.background);
  std::map<std::string, std::set<std::string>> ga, gb;
  for (const Group& g : a.groups) ga[g.name] = names_of(a, g.objects);
  for (const Group& g : b.groups) gb[g.name] = names_of(b, g.objects);
  EXPECT_EQ(gb, ga);
}

// An octahedron with per-vertex normals; triangles alternate between two materials.
Mesh octahedron(MaterialId m0, MaterialId m1) {
  Mesh m;
  m.positions = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  m.normals = m.positions;
  m.indices = {0, 2, 4, 2, 1, 4, 1, 3, 4, 3, 0, 4, 2, 0, 5, 1, 2, 5, 3, 1, 5, 0, 3, 5};
  m.materials = {m0, m0, m1, m1, m1, m0, m0, m1};
  return m;
}

Mesh flat_box(const glm::vec3& lo, const glm::vec3& hi, MaterialId mat) {
  Mesh m;
  for (int i = 0; i < 8; ++i)
    m.positions.push_back({(i & 1) ? hi.x : lo.x, (i & 2) ? hi.y : lo.y, (i & 4) ? hi.z : lo.z});
  m.indices = {0, 2, 1, 1, 2, 3, 4, 5, 6, 5, 7, 6, 0, 1, 4, 1, 5, 4,
               2, 6, 3, 3, 6, 7, 0, 4, 2, 2, 4, 6, 1, 3, 5, 3, 7, 5};
  m.materials.assign(12, mat);
  return m;
}

SceneDesc hand_built_scene() {
  SceneDesc s;
  s.add_material({.name = "paint",
                  .diffuse = {0.6f, 0.05f, 0.04f},
                  .specular = {0.5f, 0.5f, 0.5f},
                  .shininess = 80,
                  .reflectance = {0.12f, 0.12f, 0.12f}});
  s.add_material({.name = "glass",
                  .diffuse = {0, 0, 0},
                  .specular = {0.8f, 0.8f, 0.8f},
                  .shininess = 400,
                  .transmission = {0.9f, 0.95f, 0.9f},
                  .ior = 1.52f});
  s.add_material({.name = "lamp", .diffuse = {0.1f, 0.1f, 0.1f}, .emission = {4.0f, 3.5f, 1.0f / 3.0f}});
  s.add_material({.name = "", .diffuse = {1.0f / 7.0f, 0.3f, 2.0f}});
  const glm::mat4 turned = glm::translate(glm::mat4(1.0f), {0.7f, 0.4f, 0.9f}) *
                           glm::rotate(glm::mat4(1.0f), 0.3f, glm::normalize(glm::vec3(1, 2, 3))) *
                           glm::scale(glm::mat4(1.0f), {1.0f, 2.0f, 0.5f});
  s.objects.push_back({"body", flat_box({-2, 0, -1}, {2, 1, 1}, 0), glm::mat4(1.0f)});
  s.objects.push_back({"ball", octahedron(1, 2), glm::translate(glm::mat4(1.0f), {3.0f, 0.7f, 1.6f})});
  s.objects.push_back({"door", flat_box({-1.4f, 0, 0}, {0, 0.68f, 0.06f}, 0), turned});
  s.objects.push_back(
      {"handle", octahedron(3, 0), turned * glm::translate(glm::mat4(1.0f), {-1.1f, 0.5f, 0.08f})});
  s.objects.push_back({"window", flat_box({-0.5f, 0, 0}, {0.5f, 0.5f, 0.04f}, 1),
                       glm::rotate(glm::mat4(1.0f), 1.0f, glm::vec3(0, 1, 0))});
  s.groups.push_back({"door", {2, 3}});
  s.groups.push_back({"car", {0, 2, 3, 4}});
  s.groups.push_back({"round", {1}});
  s.lights.push_back({.name = "bulb",
                      .type = Light::Type::Point,
                      .position = {3.0f, 6.0f, 4.0f},
                      .intensity = {45.0f, 43.0f, 40.0f}});
  s.lights.push_back({.name = "sun",
                      .type = Light::Type::Directional,
                      .direction = {-0.4f, -1.0f, -0.3f},
                      .intensity = {0.45f, 0.45f, 0.5f}});
  s.lights.push_back({.name = "",
                      .type = Light::Type::Directional,
                      .direction = {0.0f, -1.0f, 0.0f},
                      .intensity = {0.0f, 0.0f, 0.0f}});
  s.camera = {.eye = {4.8f, 3.0f, 7.6f}, .target = {0.0f, 0.9f, 0.0f}, .up = {0, 1, 0}, .fov_deg = 38.5f};
  s.ambient = {0.06f, 0.06f, 0.07f};
  s.background = {0.35f, 0.45f, 0.6f};
  return s;
}

TEST(GltfWriter, RoundTripHandBuiltScene) {
  TempDir dir;
  const SceneDesc a = hand_built_scene();
  a.validate();
  const std::string path = dir.file("hand.gltf");
  write_gltf(a, path);
  const SceneDesc b = load_scene_file(path);
  expect_same_scene(a, b);
  EXPECT_EQ(names_of(b, b.resolve("door")), (std::set<std::string>{"door", "handle"}));

  // Writing what was read gives the same scene again.
  const std::string again = dir.file("again.gltf");
  write_gltf(b, again);
  expect_same_scene(b, load_gltf(again));
}

TEST(GltfWriter, RoundTripDemoScene) {
  TempDir dir;
  const SceneDesc a = demo_scene();
  const std::string path = dir.file("demo.gltf");
  write_gltf(a, path);
  expect_same_scene(a, load_gltf(path));
}

TEST(GltfWriter, RejectsOverlappingGroups) {
  TempDir dir;
  SceneDesc s = hand_built_scene();
  s.groups.push_back({"left", {0, 1}});
  s.groups.push_back({"right", {1, 4}});
  const std::string path = dir.file("overlap.gltf");
  try {
    write_gltf(s, path);
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_EQ(msg.rfind(path + ": ", 0), 0u) << msg;
    EXPECT_NE(msg.find("overlap"), std::string::npos) << msg;
  }
}

// An unnamed node takes its mesh's name (as 2CylinderEngine.glb's parts are named), kept
// unique where nodes share the mesh; a node's own name comes first, and a node whose mesh
// has no name either is named after its index.
TEST(GltfLoader, UnnamedNodesTakeTheirMeshsName) {
  TempDir dir;
  TriangleGltf g;
  g.doc["meshes"].push_back(g.doc["meshes"][0]);  // mesh 1: the same triangle, unnamed
  g.doc["meshes"][0]["name"] = "Piston_123";
  g.doc["nodes"] = json::array({{{"mesh", 0}}, {{"mesh", 0}, {"translation", {2, 0, 0}}},
                                {{"mesh", 0}, {"name", "crank"}, {"translation", {4, 0, 0}}},
                                {{"mesh", 1}, {"translation", {6, 0, 0}}}});
  g.doc["scenes"][0]["nodes"] = {0, 1, 2, 3};
  EXPECT_EQ(object_names(load_scene_file(g.write(dir))),
            (std::vector<std::string>{"Piston_123", "Piston_123.1", "crank", "node3"}));
}

// ---------------------------------------------------------------------------------------
// Broken files: each fails with one line naming the file and the problem.

TEST(BrokenScene, MissingFile) {
  TempDir dir;
  expect_load_error(dir.file("nothere.gltf"), "no such file");
  expect_load_error(dir.file("nothere.obj"), "no such file");
}

// A directory or a FIFO is said as such, not as a file of an unknown format (and a FIFO is
// not opened: that would wait for a writer).
TEST(BrokenScene, ADirectoryOrAFifoIsSaidAsSuch) {
  TempDir dir;
  std::filesystem::create_directory(dir.file("models"));
  expect_load_error(dir.file("models"), "a directory, not a scene file");
  ASSERT_EQ(::mkfifo(dir.file("pipe.gltf").c_str(), 0600), 0);
  expect_load_error(dir.file("pipe.gltf"), "not a regular file");
}

TEST(BrokenScene, UnknownFileExtension) {
  TempDir dir;
  const std::string path = dir.file("car.fbx");
  write_text(path, "whatever");
  expect_load_error(path, "unknown scene format '.fbx'");
  const std::string none = dir.file("car");
  write_text(none, "whatever");
  expect_load_error(none, "unknown scene format");
}

TEST(BrokenScene, EmptyGltfFile) {
  TempDir dir;
  const std::string path = dir.file("empty.gltf");
  write_text(path, "");
  expect_load_error(path, "empty");
}

TEST(BrokenScene, EmptyObjFile) {
  TempDir dir;
  const std::string path = dir.file("empty.obj");
  write_text(path, "");
  expect_load_error(path, "contains no triangles");
  const std::string no_faces = dir.file("nofaces.obj");
  write_text(no_faces, "v 0 0 0\nv 1 0 0\nv 0 1 0\nl 1 2\n");
  expect_load_error(no_faces, "contains no triangles");
}

TEST(BrokenScene, GltfNotJson) {
  TempDir dir;
  const std::string path = dir.file("text.gltf");
  write_text(path, "this is not JSON\nat all\n");
  expect_load_error(path, "invalid JSON");
  const std::string cut = dir.file("cut.gltf");
  write_text(cut, TriangleGltf().doc.dump(2).substr(0, 60));
  expect_load_error(cut, "invalid JSON");
  const std::string array = dir.file("array.gltf");
  write_text(array, "[1, 2, 3]");
  expect_load_error(array, "not an object");
}

TEST(BrokenScene, GltfMissingBufferFile) {
  TempDir dir;
  TriangleGltf g;
  g.doc["buffers"][0]["uri"] = "nothere.bin";
  expect_load_error(g.write(dir), "nothere.bin");
}

TEST(BrokenScene, GltfIndexOutOfRange) {
  TempDir dir;
  TriangleGltf g({0, 0, 0, 1, 0, 0, 0, 1, 0}, {0, 1, 3});
  expect_load_error(g.write(dir), "vertex index 3 out of range");
}

TEST(BrokenScene, GltfAccessorPastEndOfBuffer) {
  TempDir dir;
  {
    TriangleGltf g;
    g.doc["accessors"][0]["count"] = 4;  // 48 bytes from a 36-byte view
    expect_load_error(g.write(dir, "count.gltf"), "accessor 0 reads past the end of buffer view 0");
  }
  {
    TriangleGltf g;
    g.doc["accessors"][0]["byteOffset"] = 4;
    expect_load_error(g.write(dir, "offset.gltf"), "accessor 0 reads past the end of buffer view 0");
  }
  {
    TriangleGltf g;
    g.doc["bufferViews"][1]["byteLength"] = 600;  // longer than the buffer
    expect_load_error(g.write(dir, "view.gltf"), "buffer view 1 reaches past the end of buffer 0");
  }
  {
    TriangleGltf g;
    g.doc["bufferViews"][0]["byteStride"] = 8;  // less than a VEC3 of floats
    expect_load_error(g.write(dir, "stride.gltf"), "stride");
  }
  {
    TriangleGltf g;
    g.doc["accessors"][1]["componentType"] = 5126;  // float indices
    expect_load_error(g.write(dir, "ctype.gltf"), "accessor 1 (indices) must be unsigned");
  }
}

TEST(BrokenScene, GltfNaNPosition) {
  TempDir dir;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  TriangleGltf g({0, 0, 0, nan, 0, 0, 0, 1, 0});
  expect_load_error(g.write(dir), "accessor 0 (POSITION): element 1 is NaN");
}

TEST(BrokenScene, GltfInfinitePosition) {
  TempDir dir;
  const float inf = std::numeric_limits<float>::infinity();
  TriangleGltf g({0, 0, 0, 1, 0, 0, 0, -inf, 0});
  expect_load_error(g.write(dir), "infinite");
}

TEST(BrokenScene, GltfInfiniteTransform) {
  TempDir dir;
  TriangleGltf g;
  g.doc["nodes"][0]["translation"] = {0, 1e39, 0};  // beyond float
  expect_load_error(g.write(dir), "node 0: world transform is NaN or infinite");
}

TEST(BrokenScene, GltfWrongJsonTypes) {
  TempDir dir;
  struct Variant {
    const char* name;
    void (*apply)(json&);
    const char* keyword;
  };
  const Variant variants[] = {
      {"nodes_number", [](json& d) { d["nodes"] = 5; }, "'nodes' must be an array"},
      {"node_not_object", [](json& d) { d["nodes"][0] = "tri"; }, "node 0 is not a JSON object"},
      {"children_string", [](json& d) { d["nodes"][0]["children"] = "x"; }, "node 0: 'children' must be"},
      {"children_negative", [](json& d) { d["nodes"][0]["children"] = {-1}; }, "'children' must be"},
      {"mesh_string", [](json& d) { d["nodes"][0]["mesh"] = "0"; }, "node 0: 'mesh' must be an index"},
      {"mesh_float", [](json& d) { d["nodes"][0]["mesh"] = 0.5; }, "'mesh' must be an index"},
      {"translation_bad",
       [](json& d) {
         d["nodes"][0]["translation"] = {1, "a", 3};
       },
       "'translation' must be"},
      {"matrix_short",
       [](json& d) {
         d["nodes"][0]["matrix"] = {1, 0, 0, 1};
       },
       "'matrix' must be an array of 16"},
      {"count_string", [](json& d) { d["accessors"][0]["count"] = "three"; }, "accessor 0: 'count' must be"},
      {"type_number", [](json& d) { d["accessors"][0]["type"] = 3; }, "'type' must be a string"},
      {"scene_nodes_string", [](json& d) { d["scenes"][0]["nodes"] = "a"; }, "scene 0: 'nodes' must be"},
      {"scene_string", [](json& d) { d["scene"] = "main"; }, "glTF 1.0, which is not supported"},
      {"attributes_number", [](json& d) { d["meshes"][0]["primitives"][0]["attributes"] = 5; },
       "'attributes' must be"},
      {"primitives_missing", [](json& d) { d["meshes"][0].erase("primitives"); }, "'primitives' is missing"},
      {"buffers_object", [](json& d) { d["buffers"] = json::object(); }, "'buffers' must be an array"},
      {"byte_length_string", [](json& d) { d["bufferViews"][0]["byteLength"] = "36"; },
       "'byteLength' must be"},
      {"base_color_string",
       [](json& d) {
         d["materials"] = json::array({{{"pbrMetallicRoughness", {{"baseColorFactor", "red"}}}}});
       },
       "'baseColorFactor' must be"},
      {"asset_missing", [](json& d) { d.erase("asset"); }, "'asset' is missing"},
      {"extras_wrong",
       [](json& d) {
         d["scenes"][0]["extras"] = {{"splitray", {{"ambient", "dark"}}}};
       },
       "extras.splitray.ambient must be a number or an array of 3 numbers"},
      {"light_ref_string",
       [](json& d) {
         d["nodes"][0]["extensions"] = {{"KHR_lights_punctual", {{"light", "sun"}}}};
       },
       "'light' must be an index"},
  };
  for (const Variant& v : variants) {
    SCOPED_TRACE(v.name);
    TriangleGltf g;
    v.apply(g.doc);
    expect_load_error(g.write(dir, std::string(v.name) + ".gltf"), v.keyword);
  }
}

TEST(BrokenScene, GltfRecursiveNodes) {
  TempDir dir;
  {
    TriangleGltf g;
    g.doc["nodes"][0]["children"] = {1};
    g.doc["nodes"][1] = {{"name", "other"}, {"children", {0}}};
    expect_load_error(g.write(dir, "ring.gltf"), "is its own ancestor (recursive node hierarchy)");
  }
  {
    TriangleGltf g;
    g.doc["nodes"][0]["children"] = {0};
    expect_load_error(g.write(dir, "self.gltf"), "node 0 is its own ancestor (recursive node hierarchy)");
  }
  {
    TriangleGltf g;  // a ring outside the scene is still an error
    g.doc["nodes"][1] = {{"children", {2}}};
    g.doc["nodes"][2] = {{"children", {1}}};
    expect_load_error(g.write(dir, "outside.gltf"), "own ancestor");
  }
  {
    TriangleGltf g;
    g.doc["nodes"][1] = {{"name", "a"}, {"children", {0}}};
    g.doc["nodes"][2] = {{"name", "b"}, {"children", {0}}};
    g.doc["scenes"][0]["nodes"] = {1, 2};
    expect_load_error(g.write(dir, "two_parents.gltf"), "node 0 has two parents");
  }
  {
    TriangleGltf g;
    g.doc["nodes"][1] = {{"name", "a"}, {"children", {0}}};
    g.doc["scenes"][0]["nodes"] = {1, 0};
    expect_load_error(g.write(dir, "root_child.gltf"), "node 0 is listed as a root but is a child of node 1");
  }
  {
    TriangleGltf g;
    g.doc["nodes"][0]["children"] = {7};
    expect_load_error(g.write(dir, "no_child.gltf"), "child 7 does not exist");
  }
}

TEST(BrokenScene, GltfUnknownRequiredExtension) {
  TempDir dir;
  TriangleGltf g;
  g.doc["extensionsRequired"] = {"KHR_lights_punctual", "EXT_mesh_gpu_instancing"};
  expect_load_error(g.write(dir), "requires unsupported extension 'EXT_mesh_gpu_instancing'");
}

// A grid of quads, its positions and indices compressed by meshoptimizer's codecs (the
// positions through the exponential filter, which rounds them to 24-bit mantissas) in
// buffer 0, buffer 1 the fallback without data, as gltfpack writes them.
struct MeshoptGrid {
  std::vector<float> positions;
  std::vector<std::uint32_t> indices;
  json doc;

  explicit MeshoptGrid(int n) {
    for (int y = 0; y <= n; ++y)
      for (int x = 0; x <= n; ++x) positions.insert(positions.end(), {x * 0.1f, y * 0.3f, std::sin(0.7f * x * y)});
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) {
        const std::uint32_t a = static_cast<std::uint32_t>(y * (n + 1) + x), b = a + 1, c = a + n + 1, d = c + 1;
        indices.insert(indices.end(), {a, b, d, a, d, c});
      }
    const std::size_t vertices = positions.size() / 3;
    std::vector<float> filtered(positions.size());
    meshopt_encodeFilterExp(filtered.data(), vertices, 12, 24, positions.data());
    std::vector<unsigned char> vb(meshopt_encodeVertexBufferBound(vertices, 12));
    vb.resize(meshopt_encodeVertexBuffer(vb.data(), vb.size(), filtered.data(), vertices, 12));
    std::vector<unsigned char> ib(meshopt_encodeIndexBufferBound(indices.size(), vertices));
    ib.resize(meshopt_encodeIndexBuffer(ib.data(), ib.size(), indices.data(), indices.size()));
    std::vector<unsigned char> bin = vb;
    while (bin.size() % 4) bin.push_back(0);
    const std::size_t ib_offset = bin.size();
    bin.insert(bin.end(), ib.begin(), ib.end());
    const std::size_t pos_len = positions.size() * 4, ind_len = indices.size() * 4;
    auto view = [](std::size_t offset, std::size_t length, json ext) {
      json v = {{"buffer", 1}, {"byteOffset", offset}, {"byteLength", length}};
      v["extensions"] = {{"EXT_meshopt_compression", ext}};
      return v;
    };
    doc = {
        {"asset", {{"version", "2.0"}}},
        {"extensionsUsed", {"EXT_meshopt_compression"}},
        {"extensionsRequired", {"EXT_meshopt_compression"}},
        {"scene", 0},
        {"scenes", json::array({{{"nodes", {0}}}})},
        {"nodes", json::array({{{"name", "grid"}, {"mesh", 0}}})},
        {"meshes", json::array({{{"primitives", json::array({{{"attributes", {{"POSITION", 0}}}, {"indices", 1}}})}}})},
        {"accessors",
         json::array({{{"bufferView", 0}, {"componentType", 5126}, {"count", vertices}, {"type", "VEC3"}},
                      {{"bufferView", 1}, {"componentType", 5125}, {"count", indices.size()}, {"type", "SCALAR"}}})},
        {"bufferViews",
         json::array({view(0, pos_len,
                           {{"buffer", 0}, {"byteLength", vb.size()}, {"byteStride", 12}, {"count", vertices},
                            {"mode", "ATTRIBUTES"}, {"filter", "EXPONENTIAL"}}),
                      view(pos_len, ind_len,
                           {{"buffer", 0}, {"byteOffset", ib_offset}, {"byteLength", ib.size()}, {"byteStride", 4},
                            {"count", indices.size()}, {"mode", "TRIANGLES"}})})},
        {"buffers", json::array({{{"byteLength", bin.size()}, {"uri", data_uri(bin)}},
                                 {{"byteLength", pos_len + ind_len},
                                  {"extensions", {{"EXT_meshopt_compression", {{"fallback", true}}}}}}})},
    };
    doc["bufferViews"][0]["byteStride"] = 12;
  }
};

TEST(GltfLoader, MeshoptCompressedViewsDecodeAtLoad) {
  TempDir dir;
  const MeshoptGrid g(9);
  write_text(dir.file("grid.gltf"), g.doc.dump());
  const SceneDesc s = load_scene_file(dir.file("grid.gltf"));
  ASSERT_EQ(s.objects.size(), 1u);
  const Mesh& m = s.objects[0].mesh;
  // The index codec keeps each triangle and its winding, and may rotate its corners.
  auto canonical = [](std::vector<std::uint32_t> ind) {
    for (std::size_t t = 0; t + 2 < ind.size(); t += 3)
      std::rotate(ind.begin() + static_cast<long>(t), std::min_element(ind.begin() + static_cast<long>(t), ind.begin() + static_cast<long>(t) + 3),
                  ind.begin() + static_cast<long>(t) + 3);
    return ind;
  };
  EXPECT_EQ(canonical(m.indices), canonical(g.indices));
  ASSERT_EQ(m.positions.size() * 3, g.positions.size());
  for (std::size_t i = 0; i < m.positions.size(); ++i)
    for (int k = 0; k < 3; ++k) {
      const float want = g.positions[3 * i + static_cast<std::size_t>(k)];
      EXPECT_NEAR(m.positions[i][k], want, 1e-6f * std::max(1.0f, std::abs(want))) << i;
    }
}

TEST(BrokenScene, GltfBadMeshoptData) {
  TempDir dir;
  MeshoptGrid g(3);
  const std::string path = dir.file("grid.gltf");
  auto ext = [&]() -> json& { return g.doc["bufferViews"][1]["extensions"]["EXT_meshopt_compression"]; };
  ext()["byteOffset"] = 0;  // the vertex stream read as indices
  write_text(path, g.doc.dump());
  expect_load_error(path, "does not decode");
  ext()["byteLength"] = 1u << 30;
  write_text(path, g.doc.dump());
  expect_load_error(path, "reaches past the end of buffer 0");
  ext()["byteLength"] = 4;
  ext()["mode"] = "LINES";
  write_text(path, g.doc.dump());
  expect_load_error(path, "mode 'LINES'");
  ext()["mode"] = "TRIANGLES";
  ext()["byteStride"] = 3;
  write_text(path, g.doc.dump());
  expect_load_error(path, "byteStride 3");
}

TEST(BrokenScene, GltfCorruptDracoData) {
  TempDir dir;
  TriangleGltf g;
  g.doc["extensionsRequired"] = {"KHR_draco_mesh_compression"};
  // The index view's bytes are no Draco stream.
  g.doc["meshes"][0]["primitives"][0]["extensions"] = {
      {"KHR_draco_mesh_compression", {{"bufferView", 1}, {"attributes", {{"POSITION", 0}}}}}};
  expect_load_error(g.write(dir), "KHR_draco_mesh_compression: cannot decode");
  g.doc["meshes"][0]["primitives"][0]["extensions"]["KHR_draco_mesh_compression"]["bufferView"] = 9;
  expect_load_error(g.write(dir), "buffer view 9 does not exist");
}

TEST(BrokenScene, GltfBadMaterialIndex) {
  TempDir dir;
  TriangleGltf g;
  g.doc["meshes"][0]["primitives"][0]["material"] = 7;
  expect_load_error(g.write(dir), "material 7 does not exist");
}

TEST(BrokenScene, GltfBadIndices) {
  TempDir dir;
  const std::pair<const char*, void (*)(json&)> cases[] = {
      {"mesh", [](json& d) { d["nodes"][0]["mesh"] = 3; }},
      {"accessor", [](json& d) { d["meshes"][0]["primitives"][0]["indices"] = 9; }},
      {"buffer view", [](json& d) { d["accessors"][0]["bufferView"] = 9; }},
      {"buffer", [](json& d) { d["bufferViews"][0]["buffer"] = 9; }},
      {"camera", [](json& d) { d["nodes"][0]["camera"] = 2; }},
      {"light",
       [](json& d) {
         d["nodes"][0]["extensions"] = {{"KHR_lights_punctual", {{"light", 0}}}};
       }},
      {"scene", [](json& d) { d["scene"] = 4; }},
      {"node", [](json& d) { d["scenes"][0]["nodes"] = {5}; }},
  };
  for (const auto& [what, apply] : cases) {
    SCOPED_TRACE(what);
    TriangleGltf g;
    apply(g.doc);
    expect_load_error(g.write(dir, std::string("bad_") + what + ".gltf"), std::string(what) + " ");
  }
}

TEST(BrokenScene, GltfNoTriangles) {
  TempDir dir;
  TriangleGltf g;
  g.doc["meshes"][0]["primitives"][0]["mode"] = 0;  // points
  expect_load_error(g.write(dir), "contains no triangles");
}

TEST(BrokenScene, GlbTruncated) {
  TempDir dir;
  TriangleGltf g;
  g.doc["buffers"] = json::array({{{"byteLength", g.bin.bytes.size()}}});
  std::vector<unsigned char> glb = test::make_glb(g.doc.dump(), g.bin.bytes);
  glb.resize(glb.size() / 2);
  const std::string path = dir.file("cut.glb");
  write_text(path, std::string(glb.begin(), glb.end()));
  expect_load_error(path, "GLB");
  // A header whose lengths disagree with each other.
  std::vector<unsigned char> bad = test::make_glb(g.doc.dump(), g.bin.bytes);
  bad[8] = 8, bad[9] = bad[10] = bad[11] = 0;  // total length 8
  const std::string lying = dir.file("lying.glb");
  write_text(lying, std::string(bad.begin(), bad.end()));
  expect_load_error(lying, "GLB JSON chunk reaches past the end of the file");
}

TEST(BrokenScene, ObjFaceIndexOutOfRange) {
  TempDir dir;
  const std::string path = dir.file("far.obj");
  write_text(path, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n");
  expect_load_error(path, "vertex index 9 out of range");
  const std::string rel = dir.file("rel.obj");
  write_text(rel, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -7\n");
  expect_load_error(rel, "out of range");
  const std::string normal = dir.file("normal.obj");
  write_text(normal, "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//4\n");
  expect_load_error(normal, "normal index 4 out of range");
  const std::string zero = dir.file("zero.obj");
  write_text(zero, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n");
  expect_load_error(zero, "zero");
}

TEST(BrokenScene, ObjNaNVertex) {
  TempDir dir;
  const std::string path = dir.file("nan.obj");
  write_text(path, "v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  expect_load_error(path, "line 1: vertex coordinate 'nan' is not a finite number");
  const std::string inf = dir.file("inf.obj");
  write_text(inf, "v 0 0 0\nv 1 1e999 0\nv 0 1 0\nf 1 2 3\n");
  expect_load_error(inf, "line 2: vertex coordinate '1e999'");
  const std::string normal = dir.file("vn.obj");
  write_text(normal, "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 inf 1\nf 1//1 2//1 3//1\n");
  expect_load_error(normal, "line 4: normal coordinate 'inf'");
}

}  // namespace
}  // namespace splitray
