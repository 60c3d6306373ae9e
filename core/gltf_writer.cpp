// SceneDesc to a .gltf with its buffer embedded. load_gltf reads the result back into the
// same scene: the Whitted materials, the camera target and up and the ambient and
// background light travel in "extras.splitray"; the rest is plain glTF that other viewers
// show approximately (see docs/scene_formats.md).

#include <tiny_gltf.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <glm/glm.hpp>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>
#include <iterator>
#include <limits>
#include <new>
#include <sstream>
#include <string>
#include <tuple>
#include <unordered_map>
#include <vector>

#include "core/atomic_file.h"
#include "core/error.h"
#include "core/scene_desc.h"
#include "core/scene_io.h"

namespace splitray {

namespace {

using tinygltf::Value;

static_assert(sizeof(glm::vec3) == 3 * sizeof(float), "positions are written as packed float VEC3");

// The shortest decimal that reads back as the same float, as a double: the file says 0.8
// rather than 0.800000011920929, and reading it back still gives the same float.
double tidy(float f) {
  char buf[64];
  auto [end, ec] = std::to_chars(buf, buf + sizeof buf, f);
  if (ec != std::errc()) return f;
  double d = f;
  std::from_chars(buf, end, d);
  return d;
}

Value number(float f) {
  return Value(tidy(f));
}
Value vec3_value(const glm::vec3& v) {
  return Value(Value::Array{number(v.x), number(v.y), number(v.z)});
}
std::vector<double> tidy3(const glm::vec3& v) {
  return {tidy(v.x), tidy(v.y), tidy(v.z)};
}

float max_component(const glm::vec3& v) {
  return std::max(v.x, std::max(v.y, v.z));
}

glm::dmat4 tidy_matrix(const glm::mat4& m) {
  glm::dmat4 d;
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r) d[c][r] = tidy(m[c][r]);
  return d;
}

std::vector<double> matrix_values(const glm::dmat4& m) {
  std::vector<double> v(16);
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r) v[c * 4 + r] = m[c][r];
  return v;
}

// A unit vector perpendicular to v (v non-zero).
glm::dvec3 perpendicular(const glm::dvec3& v) {
  const glm::dvec3 helper = std::abs(v.y) < 0.9 * glm::length(v) ? glm::dvec3(0, 1, 0) : glm::dvec3(1, 0, 0);
  return glm::normalize(glm::cross(helper, v));
}

tinygltf::Material write_material(const Material& m, std::vector<std::string>& extensions_used) {
  auto use = [&](const char* ext) {
    if (std::find(extensions_used.begin(), extensions_used.end(), ext) == extensions_used.end())
      extensions_used.push_back(ext);
  };
  auto clamp01 = [](const glm::vec3& v) { return glm::clamp(v, glm::vec3(0.0f), glm::vec3(1.0f)); };

  tinygltf::Material gm;
  gm.name = m.name;
  // An approximate PBR description for other viewers.
  const float t = std::clamp(max_component(m.transmission), 0.0f, 1.0f);
  const bool metal = max_component(m.reflectance) > 0.0f && t == 0.0f;
  const glm::vec3 base = clamp01(metal ? m.reflectance : (t > 0.0f ? m.transmission / t : m.diffuse));
  const float shininess = std::max(m.shininess, 0.0f);
  const float rough = metal ? 0.0f : std::clamp(std::pow(2.0f / (shininess + 2.0f), 0.25f), 0.0f, 1.0f);
  gm.pbrMetallicRoughness.baseColorFactor = {tidy(base.x), tidy(base.y), tidy(base.z), 1.0};
  gm.pbrMetallicRoughness.metallicFactor = metal ? 1.0 : 0.0;
  gm.pbrMetallicRoughness.roughnessFactor = tidy(rough);
  const glm::vec3 emission = glm::max(m.emission, glm::vec3(0.0f));
  const float strength = max_component(emission);
  if (strength > 1.0f) {
    gm.emissiveFactor = tidy3(emission / strength);
    gm.extensions["KHR_materials_emissive_strength"] =
        Value(Value::Object{{"emissiveStrength", number(strength)}});
    use("KHR_materials_emissive_strength");
  } else {
    gm.emissiveFactor = tidy3(emission);
  }
  if (t > 0.0f) {
    gm.extensions["KHR_materials_transmission"] = Value(Value::Object{{"transmissionFactor", number(t)}});
    use("KHR_materials_transmission");
  }
  if (m.ior != 1.5f && m.ior >= 1.0f) {
    gm.extensions["KHR_materials_ior"] = Value(Value::Object{{"ior", number(m.ior)}});
    use("KHR_materials_ior");
  }
  // The exact Whitted parameters.
  Value::Object s{{"diffuse", vec3_value(m.diffuse)},           {"specular", vec3_value(m.specular)},
                  {"shininess", number(m.shininess)},           {"reflectance", vec3_value(m.reflectance)},
                  {"transmission", vec3_value(m.transmission)}, {"ior", number(m.ior)},
                  {"emission", vec3_value(m.emission)}};
  if (m.metallic != 0.0f) s["metallic"] = number(m.metallic);
  if (m.clearcoat != 0.0f) s["clearcoat"] = number(m.clearcoat);
  gm.extras = Value(Value::Object{{"splitray", Value(std::move(s))}});
  return gm;
}

// Groups become node hierarchy. Each object is a node; a group named after one of its
// objects is that object's node, with the other members below it; any other group is an
// empty node above its members. Only nested or disjoint groups fit a tree.
struct TreeNode {
  int object = -1;                // an object's node, or
  int group = -1;                 // an empty group node; for an object node, the group it carries (or -1)
  std::vector<ObjectId> members;  // sorted
  int rank = 0;                   // 0 object, 1 object carrying a group, 2 empty group node
  int parent = -1;
  std::vector<int> children;
};

std::vector<TreeNode> build_tree(const SceneDesc& scene) {
  const std::size_t n_obj = scene.objects.size();
  std::unordered_map<std::string, ObjectId> object_by_name;
  for (std::size_t i = 0; i < n_obj; ++i)
    object_by_name.emplace(scene.objects[i].name, static_cast<ObjectId>(i));

  struct G {
    int index;
    std::vector<ObjectId> members;
  };
  std::vector<G> groups;
  std::unordered_map<std::string, int> seen;
  for (std::size_t g = 0; g < scene.groups.size(); ++g) {
    const Group& grp = scene.groups[g];
    std::vector<ObjectId> members = grp.objects;
    std::sort(members.begin(), members.end());
    members.erase(std::unique(members.begin(), members.end()), members.end());
    if (members.empty()) continue;  // selects nothing; not representable
    auto named = object_by_name.find(grp.name);
    if (members.size() == 1 && named != object_by_name.end() && named->second == members[0])
      continue;  // redundant
    if (!seen.emplace(grp.name, static_cast<int>(g)).second)
      throw Error("two groups are named '" + grp.name + "'");
    groups.push_back({static_cast<int>(g), std::move(members)});
  }
  for (std::size_t a = 0; a < groups.size(); ++a)
    for (std::size_t b = a + 1; b < groups.size(); ++b) {
      const auto& A = groups[a].members;
      const auto& B = groups[b].members;
      std::vector<ObjectId> common;
      std::set_intersection(A.begin(), A.end(), B.begin(), B.end(), std::back_inserter(common));
      if (!common.empty() && common.size() != std::min(A.size(), B.size()))
        throw Error("groups '" + scene.groups[groups[a].index].name + "' and '" +
                    scene.groups[groups[b].index].name +
                    "' overlap without one containing the other, which a glTF node hierarchy cannot express");
    }

  std::vector<TreeNode> nodes(n_obj);
  for (std::size_t i = 0; i < n_obj; ++i) {
    nodes[i].object = static_cast<int>(i);
    nodes[i].members = {static_cast<ObjectId>(i)};
  }
  for (const G& g : groups) {
    const std::string& name = scene.groups[g.index].name;
    auto named = object_by_name.find(name);
    if (named != object_by_name.end() &&
        std::binary_search(g.members.begin(), g.members.end(), named->second)) {
      TreeNode& t = nodes[named->second];
      t.group = g.index;
      t.members = g.members;
      t.rank = 1;
    } else {
      TreeNode t;
      t.group = g.index;
      t.members = g.members;
      t.rank = 2;
      nodes.push_back(std::move(t));
    }
  }

  // Each node's parent: the smallest node above it that contains its members.
  auto key = [&](int i) { return std::make_tuple(nodes[i].members.size(), nodes[i].rank, -i); };
  std::vector<int> holders;
  for (std::size_t i = 0; i < nodes.size(); ++i)
    if (nodes[i].rank > 0) holders.push_back(static_cast<int>(i));
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    int best = -1;
    for (int h : holders) {
      if (h == static_cast<int>(i) || !(key(h) > key(static_cast<int>(i)))) continue;
      const auto& H = nodes[h].members;
      const auto& S = nodes[i].members;
      if (!std::includes(H.begin(), H.end(), S.begin(), S.end())) continue;
      if (best < 0 || key(h) < key(best)) best = h;
    }
    nodes[i].parent = best;
    if (best >= 0) nodes[best].children.push_back(static_cast<int>(i));
  }

  // Every group must select exactly the objects below its node.
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    if (nodes[i].rank == 0) continue;
    std::vector<ObjectId> below;
    std::vector<int> stack{static_cast<int>(i)};
    while (!stack.empty()) {
      const int v = stack.back();
      stack.pop_back();
      if (nodes[v].object >= 0) below.push_back(static_cast<ObjectId>(nodes[v].object));
      stack.insert(stack.end(), nodes[v].children.begin(), nodes[v].children.end());
    }
    std::sort(below.begin(), below.end());
    if (below != nodes[i].members)
      throw Error("group '" + scene.groups[nodes[i].group].name +
                  "' cannot be written as a glTF node subtree together with the other groups");
  }
  return nodes;
}

struct BufferBuilder {
  tinygltf::Model& model;

  int add_view(const void* data, std::size_t bytes, int target) {
    auto& buf = model.buffers[0].data;
    while (buf.size() % 4) buf.push_back(0);
    tinygltf::BufferView bv;
    bv.buffer = 0;
    bv.byteOffset = buf.size();
    bv.byteLength = bytes;
    bv.target = target;
    const auto* p = static_cast<const unsigned char*>(data);
    buf.insert(buf.end(), p, p + bytes);
    model.bufferViews.push_back(bv);
    return static_cast<int>(model.bufferViews.size() - 1);
  }

  int add_accessor(int view, std::size_t byte_offset, int component_type, std::size_t count, int type) {
    tinygltf::Accessor a;
    a.bufferView = view;
    a.byteOffset = byte_offset;
    a.componentType = component_type;
    a.count = count;
    a.type = type;
    model.accessors.push_back(a);
    return static_cast<int>(model.accessors.size() - 1);
  }
};

void write(const SceneDesc& scene, const std::string& path) {
  scene.validate();
  for (const ObjectDesc& o : scene.objects)
    if (o.mesh.triangle_count() == 0) throw Error("object '" + o.name + "' has no triangles");

  tinygltf::Model model;
  model.asset.version = "2.0";
  model.asset.generator = "splitray";
  model.buffers.resize(1);
  BufferBuilder bb{model};

  for (const Material& m : scene.materials)
    model.materials.push_back(write_material(m, model.extensionsUsed));

  // Objects: node i holds mesh i, with one primitive per run of triangles of one material.
  const std::size_t n_obj = scene.objects.size();
  for (std::size_t i = 0; i < n_obj; ++i) {
    const ObjectDesc& o = scene.objects[i];
    const Mesh& m = o.mesh;
    tinygltf::Mesh gm;
    gm.name = o.name;
    const int pos_view =
        bb.add_view(m.positions.data(), m.positions.size() * sizeof(glm::vec3), TINYGLTF_TARGET_ARRAY_BUFFER);
    const int pos_acc =
        bb.add_accessor(pos_view, 0, TINYGLTF_COMPONENT_TYPE_FLOAT, m.positions.size(), TINYGLTF_TYPE_VEC3);
    const Bounds lb = o.local_bounds();
    model.accessors[pos_acc].minValues = {lb.lo.x, lb.lo.y, lb.lo.z};
    model.accessors[pos_acc].maxValues = {lb.hi.x, lb.hi.y, lb.hi.z};
    int nrm_acc = -1;
    if (!m.normals.empty()) {
      const int nrm_view =
          bb.add_view(m.normals.data(), m.normals.size() * sizeof(glm::vec3), TINYGLTF_TARGET_ARRAY_BUFFER);
      nrm_acc =
          bb.add_accessor(nrm_view, 0, TINYGLTF_COMPONENT_TYPE_FLOAT, m.normals.size(), TINYGLTF_TYPE_VEC3);
    }
    const int idx_view = bb.add_view(m.indices.data(), m.indices.size() * sizeof(std::uint32_t),
                                     TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
    const std::size_t tris = m.triangle_count();
    for (std::size_t t0 = 0; t0 < tris;) {
      std::size_t t1 = t0 + 1;
      while (t1 < tris && m.materials[t1] == m.materials[t0]) ++t1;
      tinygltf::Primitive p;
      p.attributes["POSITION"] = pos_acc;
      if (nrm_acc >= 0) p.attributes["NORMAL"] = nrm_acc;
      p.indices = bb.add_accessor(idx_view, t0 * 3 * sizeof(std::uint32_t),
                                  TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT, (t1 - t0) * 3, TINYGLTF_TYPE_SCALAR);
      p.material = static_cast<int>(m.materials[t0]);
      p.mode = TINYGLTF_MODE_TRIANGLES;
      gm.primitives.push_back(std::move(p));
      t0 = t1;
    }
    model.meshes.push_back(std::move(gm));
    tinygltf::Node node;
    node.name = o.name;
    node.mesh = static_cast<int>(i);
    model.nodes.push_back(std::move(node));
  }
  model.buffers[0].data.resize((model.buffers[0].data.size() + 3) / 4 * 4, 0);
  if (model.buffers[0].data.size() > std::numeric_limits<std::uint32_t>::max() / 4 * 3)
    throw Error("the scene is too large for a glTF file with an embedded buffer");

  // Groups as hierarchy; node transforms relative to the parent's.
  std::vector<TreeNode> tree = build_tree(scene);
  std::vector<int> gltf_index(tree.size());
  for (std::size_t t = 0; t < tree.size(); ++t) {
    if (tree[t].object >= 0) {
      gltf_index[t] = tree[t].object;
    } else {
      tinygltf::Node node;
      node.name = scene.groups[tree[t].group].name;
      gltf_index[t] = static_cast<int>(model.nodes.size());
      model.nodes.push_back(std::move(node));
    }
  }
  // Parents before children: a parent holds more members, or as many with a higher rank.
  std::vector<int> order(tree.size());
  for (std::size_t t = 0; t < tree.size(); ++t) order[t] = static_cast<int>(t);
  std::sort(order.begin(), order.end(), [&](int a, int b) {
    return std::make_tuple(tree[a].members.size(), tree[a].rank, -a) >
           std::make_tuple(tree[b].members.size(), tree[b].rank, -b);
  });
  std::vector<glm::dmat4> world(tree.size(), glm::dmat4(1.0));
  tinygltf::Scene gscene;
  for (int t : order) {
    const TreeNode& tn = tree[t];
    tinygltf::Node& node = model.nodes[gltf_index[t]];
    const glm::dmat4 parent_world = tn.parent >= 0 ? world[tn.parent] : glm::dmat4(1.0);
    if (tn.object >= 0) {
      world[t] = tidy_matrix(scene.objects[tn.object].transform);
      glm::dmat4 local = world[t];
      if (tn.parent >= 0) {
        const double det = glm::determinant(parent_world);
        if (!(std::abs(det) > 0.0) || !std::isfinite(det))
          throw Error("object '" + scene.objects[tn.object].name +
                      "' is written below a node with a singular transform");
        local = glm::inverse(parent_world) * world[t];
      }
      node.matrix = matrix_values(local);
    } else {
      world[t] = parent_world;  // empty group nodes carry the identity
    }
    if (tn.parent < 0) gscene.nodes.push_back(gltf_index[t]);
    for (int c : tn.children) node.children.push_back(gltf_index[c]);
    std::sort(node.children.begin(), node.children.end());
  }
  std::sort(gscene.nodes.begin(), gscene.nodes.end());

  // Lights: KHR_lights_punctual on nodes of their own.
  for (std::size_t l = 0; l < scene.lights.size(); ++l) {
    const Light& light = scene.lights[l];
    tinygltf::Light gl;
    gl.name = light.name;
    const float m =
        std::max({std::abs(light.intensity.x), std::abs(light.intensity.y), std::abs(light.intensity.z)});
    const double md = tidy(m);
    if (m > 0.0f) {
      gl.color = {light.intensity.x / md, light.intensity.y / md, light.intensity.z / md};
      gl.intensity = md;
    } else {
      gl.color = {1.0, 1.0, 1.0};
      gl.intensity = 0.0;
    }
    tinygltf::Node node;
    node.name = light.name;
    if (light.type == Light::Type::Point) {
      gl.type = "point";
      node.translation = tidy3(light.position);
    } else {
      gl.type = "directional";
      const glm::dvec3 d = glm::normalize(glm::dvec3(light.direction));
      const glm::dvec3 z = -d;  // the light shines along its node's -Z
      const glm::dvec3 x = perpendicular(z);
      const glm::dvec3 y = glm::cross(z, x);
      const glm::dquat q = glm::quat_cast(glm::dmat3(x, y, z));
      node.rotation = {q.x, q.y, q.z, q.w};
      const double length = glm::length(glm::dvec3(light.direction));
      if (length != 1.0)
        gl.extras =
            Value(Value::Object{{"splitray", Value(Value::Object{{"direction_length", Value(length)}})}});
    }
    model.lights.push_back(std::move(gl));
    node.extensions["KHR_lights_punctual"] = Value(Value::Object{{"light", Value(static_cast<int>(l))}});
    gscene.nodes.push_back(static_cast<int>(model.nodes.size()));
    model.nodes.push_back(std::move(node));
  }

  // The camera: a node looking down its -Z with +Y up; target distance and the exact up
  // vector (in the camera's frame) go in extras.
  {
    const Camera& c = scene.camera;
    const glm::dvec3 eye(tidy(c.eye.x), tidy(c.eye.y), tidy(c.eye.z));
    const glm::dvec3 to_target = glm::dvec3(c.target) - glm::dvec3(c.eye);
    const double distance = glm::length(to_target);
    const glm::dvec3 f = to_target / distance;
    const glm::dvec3 up(c.up);
    glm::dvec3 r = glm::cross(f, up);
    r = glm::length(r) > 1e-12 * std::max(1.0, glm::length(up)) ? glm::normalize(r) : perpendicular(f);
    const glm::dvec3 u = glm::cross(r, f);
    glm::dmat4 m(1.0);
    m[0] = glm::dvec4(r, 0.0);
    m[1] = glm::dvec4(u, 0.0);
    m[2] = glm::dvec4(-f, 0.0);
    m[3] = glm::dvec4(eye, 1.0);
    const glm::dvec3 up_local(glm::dot(up, r), glm::dot(up, u), glm::dot(up, -f));

    tinygltf::Camera cam;
    cam.type = "perspective";
    cam.name = "camera";
    cam.perspective.yfov = glm::radians(static_cast<double>(c.fov_deg));
    cam.perspective.aspectRatio = 16.0 / 9.0;
    cam.perspective.znear = 0.01;
    const Bounds b = scene.bounds();
    const double extent = b.empty() ? 0.0 : glm::length(glm::dvec3(b.extent()));
    cam.perspective.zfar = std::max(1000.0, 10.0 * (distance + extent + glm::length(eye)));
    cam.extras = Value(Value::Object{
        {"splitray", Value(Value::Object{{"target_distance", Value(distance)},
                                         {"up", Value(Value::Array{Value(up_local.x), Value(up_local.y),
                                                                   Value(up_local.z)})}})}});
    model.cameras.push_back(std::move(cam));
    tinygltf::Node node;
    node.name = "camera";
    node.camera = 0;
    node.matrix = matrix_values(m);
    gscene.nodes.push_back(static_cast<int>(model.nodes.size()));
    model.nodes.push_back(std::move(node));
  }

  gscene.name = "scene";
  Value::Object look{{"ambient", vec3_value(scene.ambient)}, {"background", vec3_value(scene.background)}};
  if (scene.sky) {
    look["sky_zenith"] = vec3_value(scene.sky->zenith);
    look["sky_up"] = vec3_value(scene.sky->up);
  }
  gscene.extras = Value(Value::Object{{"splitray", Value(std::move(look))}});
  model.scenes.push_back(std::move(gscene));
  model.defaultScene = 0;

  // Into memory (buffers embedded), then written whole: a full disk leaves no half file.
  tinygltf::TinyGLTF writer;
  std::ostringstream text;
  if (!writer.WriteGltfSceneToStream(&model, text, /*prettyPrint=*/true, /*writeBinary=*/false))
    throw Error("cannot encode the scene");
  write_file_atomically(path, text.str());
}

}  // namespace

void check_gltf_path(const std::string& path) {
  const bool gltf = path.size() > 5 && [&] {
    std::string tail = path.substr(path.size() - 5);
    std::transform(tail.begin(), tail.end(), tail.begin(), [](unsigned char c) { return std::tolower(c); });
    return tail == ".gltf";
  }();
  if (!gltf) throw Error(path + ": the scene is written as glTF: name it .gltf");
}

void write_gltf(const SceneDesc& scene, const std::string& path) {
  check_gltf_path(path);
  try {
    write(scene, path);
  } catch (const std::bad_alloc&) {
    throw Error(path + ": out of memory");
  } catch (const Error& e) {
    if (std::string(e.what()).rfind(path + ":", 0) == 0) throw;
    throw Error(path + ": " + one_line(e.what()));
  } catch (const std::exception& e) {
    throw Error(path + ": " + one_line(e.what()));
  }
}

}  // namespace splitray
