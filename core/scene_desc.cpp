#include "core/scene_desc.h"

#include <algorithm>
#include <cmath>
#include <unordered_set>

#include "core/camera.h"
#include "core/error.h"
#include "core/names.h"

namespace splitray {

namespace {

bool finite(const glm::vec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }

bool finite(const glm::mat4& m) {
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r)
      if (!std::isfinite(m[c][r])) return false;
  return true;
}

}  // namespace

Bounds Bounds::transformed(const glm::mat4& m) const {
  Bounds out;
  if (empty()) return out;
  for (int i = 0; i < 8; ++i) {
    glm::vec3 corner{(i & 1) ? hi.x : lo.x, (i & 2) ? hi.y : lo.y, (i & 4) ? hi.z : lo.z};
    out.add(glm::vec3(m * glm::vec4(corner, 1.0f)));
  }
  return out;
}

Bounds ObjectDesc::local_bounds() const {
  Bounds b;
  for (const auto& p : mesh.positions) b.add(p);
  return b;
}

void SceneDesc::validate() const {
  std::unordered_set<std::string> names;
  for (std::size_t i = 0; i < objects.size(); ++i) {
    const ObjectDesc& o = objects[i];
    const std::string what = "object '" + o.name + "'";
    if (o.name.empty()) throw Error("object " + std::to_string(i) + " has no name");
    if (!names.insert(o.name).second) throw Error("two objects are named '" + o.name + "'");
    const Mesh& m = o.mesh;
    if (m.indices.size() % 3 != 0) throw Error(what + ": index count is not a multiple of 3");
    if (m.materials.size() != m.triangle_count())
      throw Error(what + ": needs one material per triangle");
    if (!m.normals.empty() && m.normals.size() != m.positions.size())
      throw Error(what + ": normal count differs from position count");
    for (auto idx : m.indices)
      if (idx >= m.positions.size()) throw Error(what + ": vertex index " + std::to_string(idx) + " out of range");
    for (auto mat : m.materials)
      if (mat >= materials.size()) throw Error(what + ": material " + std::to_string(mat) + " out of range");
    for (const auto& p : m.positions)
      if (!finite(p)) throw Error(what + ": position is NaN or infinite");
    for (const auto& n : m.normals)
      if (!finite(n)) throw Error(what + ": normal is NaN or infinite");
    for (const auto* uv : {&m.uv0, &m.uv1}) {
      if (!uv->empty() && uv->size() != m.positions.size())
        throw Error(what + ": texture coordinate count differs from position count");
      for (const glm::vec2& t : *uv)
        if (!std::isfinite(t.x) || !std::isfinite(t.y)) throw Error(what + ": texture coordinate is NaN or infinite");
    }
    if (!m.colors.empty() && m.colors.size() != m.positions.size())
      throw Error(what + ": vertex colour count differs from position count");
    for (const auto& c : m.colors)
      if (!finite(c)) throw Error(what + ": vertex colour is NaN or infinite");
    if (!finite(o.transform)) throw Error(what + ": transform is NaN or infinite");
  }
  for (const Group& g : groups) {
    // A group may share its name with an object only if it holds it (a mesh node with
    // children): the name then selects the whole subtree.
    if (names.count(g.name) && std::none_of(g.objects.begin(), g.objects.end(), [&](ObjectId id) {
          return id < objects.size() && objects[id].name == g.name;
        }))
      throw Error("group '" + g.name + "' has the name of an object outside it");
    for (auto id : g.objects)
      if (id >= objects.size()) throw Error("group '" + g.name + "': object " + std::to_string(id) + " out of range");
  }
  for (const Material& m : materials)
    for (const TextureRef* t : m.textures())
      if (t->present() && (static_cast<std::size_t>(t->image) >= textures.size() || !textures[t->image] ||
                           t->texcoord < 0 || t->texcoord > 1))
        throw Error("material '" + m.name + "': texture " + std::to_string(t->image) + " or its texcoord " +
                    std::to_string(t->texcoord) + " out of range");
  if (lights.size() > static_cast<std::size_t>(kMaxLights))
    throw Error("the scene has " + std::to_string(lights.size()) + " lights; at most " +
                std::to_string(kMaxLights) + " are supported");
  for (const Light& l : lights)
    if (!finite(l.position) || !finite(l.direction) || !finite(l.intensity))
      throw Error("light '" + l.name + "' is NaN or infinite");
  for (const Light& l : lights)
    if (l.type == Light::Type::Directional && glm::dot(l.direction, l.direction) == 0.0f)
      throw Error("directional light '" + l.name + "' has no direction");
  if (sky && (!finite(sky->zenith) || !finite(sky->up) || std::abs(glm::length(sky->up) - 1.0f) > 1e-3f))
    throw Error("the sky's zenith colour or up direction is NaN, infinite or not unit length");
  if (const std::string problem = camera_problem(camera); !problem.empty()) throw Error("camera " + problem);
}

Bounds SceneDesc::bounds() const {
  Bounds b;
  for (const auto& o : objects) b.add(o.world_bounds());
  return b;
}

Bounds SceneDesc::model_bounds() const {
  Bounds b;
  for (const auto& o : objects)
    if (!o.ground) b.add(o.world_bounds());
  return b;
}

std::vector<ObjectId> SceneDesc::resolve(const std::string& name) const {
  for (const Group& g : groups)
    if (g.name == name) return g.objects;
  for (std::size_t i = 0; i < objects.size(); ++i)
    if (objects[i].name == name) return {static_cast<ObjectId>(i)};
  std::vector<std::string> known;
  for (const Group& g : groups) known.push_back(g.name);
  for (const auto& o : objects) known.push_back(o.name);
  throw Error("no object or group named '" + name + "'" + did_you_mean(name, known));
}

MaterialId SceneDesc::add_material(Material m) {
  materials.push_back(std::move(m));
  return static_cast<MaterialId>(materials.size() - 1);
}

}  // namespace splitray
