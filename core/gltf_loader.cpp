// glTF 2.0 (.gltf / .glb) to SceneDesc. The mapping rules are documented in
// docs/scene_formats.md; every failure is one line: "PATH: what is wrong".
//
// The file goes through three stages: a structural check of its JSON (tinygltf skips
// members of the wrong type without a word; gltf_json.cpp), tinygltf for the buffers, and
// the conversion here, which reads the accessors (gltf_accessors.cpp) and materials
// (gltf_materials.cpp) with every index, offset, stride and count checked.

#include "core/gltf_parts.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <glm/glm.hpp>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>
#include <iterator>
#include <limits>
#include <map>
#include <new>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <tuple>
#include <unordered_map>
#include <unordered_set>
#include <utility>
#include <vector>

#include "core/error.h"
#include "core/names.h"
#include "core/scene_desc.h"
#include "core/scene_io.h"

namespace splitray {

namespace {

using namespace gltf;
using nlohmann::json;

// tinygltf hands over each image's bytes (from a data URI, a GLB buffer view or a file
// beside the glTF); they are decoded later, once a material says whether they are sRGB.
// An image whose buffer view lies outside its buffer is not read (tinygltf does not check
// it): it gets a warning, as a missing image does.
struct ImageBytes {
  const tinygltf::Model* model = nullptr;  // its buffers and views are read before its images
  std::map<int, std::vector<unsigned char>> bytes;
  std::map<int, std::string> problems;  // image -> why it was not read
};
bool keep_image(tinygltf::Image* image, const int index, std::string*, std::string*, int, int,
                const unsigned char* bytes, int size, void* user) {
  ImageBytes& images = *static_cast<ImageBytes*>(user);
  if (image && image->bufferView >= 0) {
    // tinygltf has checked that the view and its buffer exist, not their extents.
    const tinygltf::BufferView& view = images.model->bufferViews.at(static_cast<std::size_t>(image->bufferView));
    const std::size_t buffer_size = images.model->buffers.at(static_cast<std::size_t>(view.buffer)).data.size();
    if (view.byteOffset > buffer_size || view.byteLength > buffer_size - view.byteOffset ||
        view.byteLength > static_cast<std::size_t>(std::numeric_limits<int>::max())) {
      images.problems[index] = "its bufferView " + std::to_string(image->bufferView) + " (bytes " +
                               std::to_string(view.byteOffset) + " + " + std::to_string(view.byteLength) +
                               ") lies outside buffer " + std::to_string(view.buffer) + " (" +
                               std::to_string(buffer_size) + " bytes)";
      return true;
    }
  }
  if (bytes && size > 0) images.bytes[index].assign(bytes, bytes + size);
  return true;  // a missing or broken image is a warning later, not a failed load
}

// The files a glTF names (buffers, images), through referenced_file(): in the glTF's
// folder or below, regular files, never the working folder (tinygltf's fallback). Why a
// file was refused is kept for the warning or error that follows.
struct SceneFolder {
  std::filesystem::path folder;
  std::map<std::string, std::string> refused;  // name as in the file -> why
};
std::optional<std::string> name_in(const SceneFolder& f, const std::string& joined) {
  const std::filesystem::path rel = std::filesystem::path(joined).lexically_relative(f.folder);
  if (rel.empty()) return std::nullopt;  // the working folder's candidate of a folder elsewhere
  return rel.generic_string();
}
bool file_exists(const std::string& joined, void* user) {
  SceneFolder& f = *static_cast<SceneFolder*>(user);
  const auto name = name_in(f, joined);
  if (!name) return false;
  try {
    referenced_file(f.folder, *name);
    return true;
  } catch (const Error& e) {
    f.refused.emplace(*name, e.what());
    return false;
  }
}
std::string expand_file_path(const std::string& path, void*) { return path; }  // no ~ or $VAR
bool read_whole_file(std::vector<unsigned char>* out, std::string* err, const std::string& joined, void* user) {
  SceneFolder& f = *static_cast<SceneFolder*>(user);
  const auto name = name_in(f, joined);
  try {
    if (!name) throw Error("'" + joined + "' lies outside the scene's folder");
    *out = read_referenced_file(f.folder, *name);
    return true;
  } catch (const Error& e) {
    if (err) *err += e.what();
    return false;
  }
}

// ---------------------------------------------------------------------------------------
// Conversion.

bool finite_mat(const glm::dmat4& m) {
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r)
      if (!std::isfinite(m[c][r])) return false;
  return true;
}

// Names handed out so far; a taken name gets the first free ".1", ".2", ...

// Limits that keep a small malicious file from asking for unbounded memory.
constexpr std::size_t kMaxTriangles = std::size_t{1} << 28;
constexpr std::size_t kMaxGroupEntries = std::size_t{1} << 26;

class Converter {
 public:
  Converter(const tinygltf::Model& model, const ImageBytes& images, const SceneFolder& folder,
            const std::string& path)
      : m_(model), images_(images), folder_(folder), path_(path) {}

  SceneDesc run() {
    check_hierarchy();
    const std::vector<int> roots = scene_roots();
    traverse(roots);

    for (std::size_t i = 0; i < m_.materials.size(); ++i)
    {
      Material m = convert_material(m_.materials[i], i);
      const tinygltf::Material& gm = m_.materials[i];
      const std::string what = "material " + idx(i) + (gm.name.empty() ? "" : " ('" + gm.name + "')");
      m.base_color_texture = texture_ref(gm.pbrMetallicRoughness.baseColorTexture, true, what);
      m.emissive_texture = texture_ref(gm.emissiveTexture, true, what);
      m.occlusion_texture = texture_ref(gm.occlusionTexture, false, what);
      m.normal_texture = texture_ref(gm.normalTexture, false, what);
      if (m.pbr) m.metal_rough_texture = texture_ref(gm.pbrMetallicRoughness.metallicRoughnessTexture, false, what);
      if (auto it = gm.extensions.find("KHR_materials_specular"); m.pbr && it != gm.extensions.end()) {
        m.specular_texture = texture_ref(extension_texture(it->second, "specularColorTexture", what), true, what);
        m.specular_weight_texture = texture_ref(extension_texture(it->second, "specularTexture", what), false, what);
      }
      if (gm.alphaMode == "MASK") {
        m.alpha_mode = AlphaMode::Mask;
        const auto& f = gm.pbrMetallicRoughness.baseColorFactor;
        m.alpha = f.size() >= 4 ? static_cast<float>(f[3]) : 1.0f;
        m.alpha_cutoff = static_cast<float>(gm.alphaCutoff);
        if (!std::isfinite(m.alpha) || !std::isfinite(m.alpha_cutoff))
          throw Error(what + ": alpha or alphaCutoff is NaN or infinite");
      } else if (gm.alphaMode == "BLEND") {
        m.alpha_mode = AlphaMode::Blend;
        const auto& f = gm.pbrMetallicRoughness.baseColorFactor;
        m.alpha = f.size() >= 4 ? std::clamp(static_cast<float>(f[3]), 0.0f, 1.0f) : 1.0f;
        if (!std::isfinite(m.alpha)) throw Error(what + ": alpha is NaN or infinite");
      }
      m.normal_scale = static_cast<float>(gm.normalTexture.scale);
      if (!std::isfinite(m.normal_scale)) throw Error(what + ": normalTexture scale is NaN or infinite");
      scene_.materials.push_back(std::move(m));
    }

    NameSet names;
    std::vector<int> object_of(m_.nodes.size(), -1);
    std::size_t triangles = 0;
    for (std::size_t n = 0; n < m_.nodes.size(); ++n) {
      if (!reached_[n]) continue;
      const tinygltf::Node& node = m_.nodes[n];
      if (node.mesh >= 0) {
        const Mesh& mesh = mesh_of(static_cast<int>(n), node.mesh);
        if (mesh.triangle_count() > 0) {
          if (triangles + mesh.triangle_count() > kMaxTriangles)
            throw Error("the scene has more than " + idx(kMaxTriangles) + " triangles");
          ObjectDesc o;
          // The node's name, else its mesh's (a mesh is one object a node), else a made-up one.
          const std::string& mesh_name = m_.meshes[static_cast<std::size_t>(node.mesh)].name;
          o.name = names.take(!node.name.empty() ? node.name : !mesh_name.empty() ? mesh_name : "node" + idx(n));
          o.mesh = mesh;
          o.transform = glm::mat4(world_[n]);
          triangles += mesh.triangle_count();
          object_of[n] = static_cast<int>(scene_.objects.size());
          scene_.objects.push_back(std::move(o));
        }
      }
      add_light(n);
    }
    if (triangles == 0) throw Error("contains no triangles");

    // Groups: every named node with children selects the objects of its subtree: in the
    // depth-first order a subtree is a run of nodes, so its objects are a run of
    // `objects_in_order` (a deep chain of named nodes costs its groups' sizes, not the
    // square of its depth).
    std::vector<std::size_t> objects_before(order_.size() + 1, 0);  // objects among order_[0, k)
    std::vector<ObjectId> objects_in_order;
    for (std::size_t k = 0; k < order_.size(); ++k) {
      const int id = object_of[order_[k]];
      objects_before[k + 1] = objects_before[k] + (id >= 0);
      if (id >= 0) objects_in_order.push_back(static_cast<ObjectId>(id));
    }
    std::size_t entries = 0;
    for (std::size_t n = 0; n < m_.nodes.size(); ++n) {
      if (!reached_[n] || m_.nodes[n].children.empty() || m_.nodes[n].name.empty()) continue;
      entries += objects_before[order_pos_[n] + subtree_size_[n]] - objects_before[order_pos_[n]];
      if (entries > kMaxGroupEntries)
        throw Error("the node hierarchy is too deep: its groups would hold more than " +
                    idx(kMaxGroupEntries) + " objects in all");
    }
    for (std::size_t n = 0; n < m_.nodes.size(); ++n) {
      const tinygltf::Node& node = m_.nodes[n];
      if (!reached_[n] || node.children.empty() || node.name.empty()) continue;
      Group g;
      g.objects.assign(objects_in_order.begin() + static_cast<std::ptrdiff_t>(objects_before[order_pos_[n]]),
                       objects_in_order.begin() +
                           static_cast<std::ptrdiff_t>(objects_before[order_pos_[n] + subtree_size_[n]]));
      if (g.objects.empty()) continue;
      std::sort(g.objects.begin(), g.objects.end());
      g.name = object_of[n] >= 0 ? scene_.objects[object_of[n]].name : names.take(node.name);
      scene_.groups.push_back(std::move(g));
    }

    pick_camera();
    read_scene_extras();
    return std::move(scene_);
  }

 private:
  // Nodes must form strict trees: one parent at most, nobody its own ancestor.
  void check_hierarchy() {
    const std::size_t n = m_.nodes.size();
    parent_.assign(n, -1);
    for (std::size_t p = 0; p < n; ++p) {
      for (int c : m_.nodes[p].children) {
        if (c < 0 || static_cast<std::size_t>(c) >= n)
          throw Error("node " + idx(p) + ": child " + std::to_string(c) + " does not exist (the file has " +
                      idx(n) + " nodes)");
        if (static_cast<std::size_t>(c) == p)
          throw Error("node " + idx(p) + " is its own ancestor (recursive node hierarchy)");
        if (parent_[c] == static_cast<int>(p))
          throw Error("node " + idx(p) + " lists child " + std::to_string(c) + " twice");
        if (parent_[c] >= 0)
          throw Error("node " + std::to_string(c) + " has two parents (nodes " + std::to_string(parent_[c]) +
                      " and " + idx(p) + ")");
        parent_[c] = static_cast<int>(p);
      }
    }
    // With one parent per node, a cycle is a ring of parent links.
    std::vector<char> state(n, 0);  // 0 unseen, 1 on the current walk, 2 done
    for (std::size_t start = 0; start < n; ++start) {
      std::vector<int> walk;
      int v = static_cast<int>(start);
      while (v >= 0 && state[v] == 0) {
        state[v] = 1;
        walk.push_back(v);
        v = parent_[v];
      }
      if (v >= 0 && state[v] == 1)
        throw Error("node " + std::to_string(v) + " is its own ancestor (recursive node hierarchy)");
      for (int w : walk) state[w] = 2;
    }
  }

  std::vector<int> scene_roots() {
    std::vector<int> roots;
    int s = m_.defaultScene;
    if (s >= 0 && static_cast<std::size_t>(s) >= m_.scenes.size())
      throw Error("default scene " + std::to_string(s) + " does not exist (the file has " +
                  idx(m_.scenes.size()) + " scenes)");
    if (s < 0 && !m_.scenes.empty()) s = 0;
    scene_index_ = s;
    if (s < 0) {
      for (std::size_t n = 0; n < m_.nodes.size(); ++n)
        if (parent_[n] < 0) roots.push_back(static_cast<int>(n));
      return roots;
    }
    std::vector<char> listed(m_.nodes.size(), 0);
    for (int r : m_.scenes[s].nodes) {
      const std::string what = "scene " + std::to_string(s);
      if (r < 0 || static_cast<std::size_t>(r) >= m_.nodes.size())
        throw Error(what + ": node " + std::to_string(r) + " does not exist (the file has " +
                    idx(m_.nodes.size()) + " nodes)");
      if (parent_[r] >= 0)
        throw Error(what + ": node " + std::to_string(r) + " is listed as a root but is a child of node " +
                    std::to_string(parent_[r]));
      if (listed[r]) throw Error(what + " lists node " + std::to_string(r) + " twice");
      listed[r] = 1;
      roots.push_back(r);
    }
    return roots;
  }

  glm::dmat4 local_matrix(std::size_t n) const {
    const tinygltf::Node& node = m_.nodes[n];
    const std::string what = "node " + idx(n);
    glm::dmat4 local(1.0);
    if (node.matrix.size() == 16) {
      for (int c = 0; c < 4; ++c)
        for (int r = 0; r < 4; ++r) local[c][r] = node.matrix[c * 4 + r];
    } else {
      glm::dvec3 t(0.0), s(1.0);
      glm::dquat q(1.0, 0.0, 0.0, 0.0);
      if (node.translation.size() == 3) t = {node.translation[0], node.translation[1], node.translation[2]};
      if (node.scale.size() == 3) s = {node.scale[0], node.scale[1], node.scale[2]};
      if (node.rotation.size() == 4) {
        q = glm::dquat(node.rotation[3], node.rotation[0], node.rotation[1], node.rotation[2]);
        const double len = glm::length(q);
        if (!std::isfinite(len)) throw Error(what + ": rotation is NaN or infinite");
        if (len == 0.0) throw Error(what + ": rotation is a zero quaternion");
        q = q / len;
      }
      local = glm::translate(glm::dmat4(1.0), t) * glm::mat4_cast(q) * glm::scale(glm::dmat4(1.0), s);
    }
    if (!finite_mat(local)) throw Error(what + ": transform is NaN or infinite");
    return local;
  }

  // Depth-first from the roots: world transforms, the visiting order and subtree sizes.
  void traverse(const std::vector<int>& roots) {
    const std::size_t n = m_.nodes.size();
    reached_.assign(n, 0);
    world_.assign(n, glm::dmat4(1.0));
    order_pos_.assign(n, 0);
    subtree_size_.assign(n, 1);
    std::vector<int> stack(roots.rbegin(), roots.rend());
    while (!stack.empty()) {
      const int v = stack.back();
      stack.pop_back();
      reached_[v] = 1;
      order_pos_[v] = order_.size();
      order_.push_back(v);
      const glm::dmat4 parent_world = parent_[v] >= 0 ? world_[parent_[v]] : glm::dmat4(1.0);
      world_[v] = parent_world * local_matrix(v);
      if (!finite_mat(world_[v]) || !finite_mat(glm::dmat4(glm::mat4(world_[v]))))
        throw Error("node " + std::to_string(v) + ": world transform is NaN or infinite");
      const auto& ch = m_.nodes[v].children;
      for (auto it = ch.rbegin(); it != ch.rend(); ++it) stack.push_back(*it);
    }
    for (auto it = order_.rbegin(); it != order_.rend(); ++it)
      if (parent_[*it] >= 0) subtree_size_[parent_[*it]] += subtree_size_[*it];
  }

  MaterialId default_material() {
    if (!default_material_) {
      Material d;
      d.name = "default";
      default_material_ = scene_.add_material(d);
    }
    return *default_material_;
  }

  const Mesh& mesh_of(int node, int mesh_index) {
    if (static_cast<std::size_t>(mesh_index) >= m_.meshes.size())
      throw Error("node " + std::to_string(node) + ": mesh " + std::to_string(mesh_index) +
                  " does not exist (the file has " + idx(m_.meshes.size()) + " meshes)");
    auto it = meshes_.find(mesh_index);
    if (it != meshes_.end()) return it->second;
    return meshes_.emplace(mesh_index, convert_mesh(mesh_index)).first->second;
  }

  // All triangle primitives of a mesh, merged; primitives sharing their vertex accessors
  // share their vertices.
  Mesh convert_mesh(int mi) {
    const tinygltf::Mesh& gm = m_.meshes[mi];
    std::vector<std::size_t> tri_prims;
    for (std::size_t p = 0; p < gm.primitives.size(); ++p) {
      const tinygltf::Primitive& prim = gm.primitives[p];
      const int mode = prim.mode < 0 ? TINYGLTF_MODE_TRIANGLES : prim.mode;
      const std::string what = "mesh " + std::to_string(mi) + " primitive " + idx(p);
      if (mode >= 0 && mode <= 3) continue;  // points and lines
      if (mode > 6) throw Error(what + ": unknown mode " + std::to_string(mode));
      if (!prim.attributes.count("POSITION")) throw Error(what + " has no POSITION attribute");
      tri_prims.push_back(p);
    }
    bool with_normals = !tri_prims.empty();
    for (std::size_t p : tri_prims)
      with_normals = with_normals && gm.primitives[p].attributes.count("NORMAL");
    // Texture coordinates and colours where any primitive has them; the others get 0 and white.
    auto any_has = [&](const char* a) {
      return std::any_of(tri_prims.begin(), tri_prims.end(),
                         [&](std::size_t p) { return gm.primitives[p].attributes.count(a) > 0; });
    };
    const bool with_uv0 = any_has("TEXCOORD_0"), with_uv1 = any_has("TEXCOORD_1"), with_colors = any_has("COLOR_0");
    auto attribute = [](const tinygltf::Primitive& prim, const char* a) {
      const auto it = prim.attributes.find(a);
      return it == prim.attributes.end() ? -1 : it->second;
    };

    Mesh mesh;
    std::map<std::tuple<int, int, int, int, int>, std::pair<std::uint32_t, std::uint32_t>> vertex_sets;  // -> (base, count)
    for (std::size_t p : tri_prims) {
      const tinygltf::Primitive& prim = gm.primitives[p];
      const std::string what = "mesh " + std::to_string(mi) + " primitive " + idx(p);
      const int pos_acc = prim.attributes.at("POSITION");
      const int nrm_acc = with_normals ? prim.attributes.at("NORMAL") : -1;
      const int uv0_acc = attribute(prim, "TEXCOORD_0"), uv1_acc = attribute(prim, "TEXCOORD_1"),
                col_acc = attribute(prim, "COLOR_0");
      auto key = std::make_tuple(pos_acc, nrm_acc, uv0_acc, uv1_acc, col_acc);
      auto found = vertex_sets.find(key);
      std::uint32_t base, count;
      std::vector<std::uint32_t> ind;
      bool have_indices = false;
      if (const tinygltf::Value* draco = draco_extension(prim)) {
        // Compressed: the vertices and indices come from the Draco data, not the accessors.
        DracoPrimitive d = decode_draco(m_, *draco, what);
        if (mesh.positions.size() + d.positions.size() > std::numeric_limits<std::uint32_t>::max())
          throw Error(what + ": too many vertices");
        base = static_cast<std::uint32_t>(mesh.positions.size());
        count = static_cast<std::uint32_t>(d.positions.size());
        if (with_normals && d.normals.empty()) throw Error(what + ": the Draco data has no NORMAL");
        mesh.positions.insert(mesh.positions.end(), d.positions.begin(), d.positions.end());
        if (with_normals) mesh.normals.insert(mesh.normals.end(), d.normals.begin(), d.normals.end());
        auto add = [&](bool with, auto& from, auto& to, auto fill) {
          if (!with) return;
          if (from.empty()) from.assign(d.positions.size(), fill);
          to.insert(to.end(), from.begin(), from.end());
        };
        add(with_uv0, d.uv0, mesh.uv0, glm::vec2(0.0f));
        add(with_uv1, d.uv1, mesh.uv1, glm::vec2(0.0f));
        add(with_colors, d.colors, mesh.colors, glm::vec3(1.0f));
        ind = std::move(d.indices);
        have_indices = true;
        for (std::uint32_t i : ind)
          if (i >= count) throw Error(what + ": Draco vertex index " + std::to_string(i) + " out of range");
      } else if (found != vertex_sets.end()) {
        std::tie(base, count) = found->second;
      } else {
        std::vector<glm::vec3> pos = read_vec3(m_, pos_acc, "POSITION");
        if (mesh.positions.size() + pos.size() > std::numeric_limits<std::uint32_t>::max())
          throw Error(what + ": too many vertices");
        base = static_cast<std::uint32_t>(mesh.positions.size());
        count = static_cast<std::uint32_t>(pos.size());
        mesh.positions.insert(mesh.positions.end(), pos.begin(), pos.end());
        if (with_normals) {
          std::vector<glm::vec3> nrm = read_vec3(m_, nrm_acc, "NORMAL");
          if (nrm.size() != pos.size())
            throw Error(what + ": NORMAL accessor " + std::to_string(nrm_acc) + " has " + idx(nrm.size()) +
                        " elements but POSITION accessor " + std::to_string(pos_acc) + " has " +
                        idx(pos.size()));
          mesh.normals.insert(mesh.normals.end(), nrm.begin(), nrm.end());
        }
        auto per_vertex = [&](int acc, const char* semantic, int n) {
          std::vector<glm::vec4> v = read_floats(m_, acc, semantic, n);
          if (v.size() != pos.size())
            throw Error(what + ": " + semantic + " accessor " + std::to_string(acc) + " has " + idx(v.size()) +
                        " elements but POSITION accessor " + std::to_string(pos_acc) + " has " + idx(pos.size()));
          return v;
        };
        auto add_uv = [&](bool with, int acc, const char* semantic, std::vector<glm::vec2>& out) {
          if (!with) return;
          if (acc < 0) {
            out.resize(out.size() + pos.size(), glm::vec2(0.0f));
            return;
          }
          for (const glm::vec4& t : per_vertex(acc, semantic, 2)) out.emplace_back(t.x, t.y);
        };
        add_uv(with_uv0, uv0_acc, "TEXCOORD_0", mesh.uv0);
        add_uv(with_uv1, uv1_acc, "TEXCOORD_1", mesh.uv1);
        if (with_colors) {
          if (col_acc < 0)
            mesh.colors.resize(mesh.colors.size() + pos.size(), glm::vec3(1.0f));
          else
            for (const glm::vec4& c : per_vertex(col_acc, "COLOR_0", 3)) mesh.colors.emplace_back(c);
        }
        vertex_sets.emplace(key, std::make_pair(base, count));
      }

      if (have_indices) {
      } else if (prim.indices >= 0) {
        ind = read_indices(m_, prim.indices);
        for (std::uint32_t i : ind)
          if (i >= count)
            throw Error(what + ": vertex index " + std::to_string(i) + " out of range (" +
                        std::to_string(count) + " vertices)");
      } else {
        ind.resize(count);
        for (std::uint32_t i = 0; i < count; ++i) ind[i] = i;
      }

      MaterialId mat;
      if (prim.material < 0)
        mat = default_material();
      else if (static_cast<std::size_t>(prim.material) >= m_.materials.size())
        throw Error(what + ": material " + std::to_string(prim.material) + " does not exist (the file has " +
                    idx(m_.materials.size()) + " materials)");
      else
        mat = static_cast<MaterialId>(prim.material);

      auto emit = [&](std::uint32_t a, std::uint32_t b, std::uint32_t c) {
        mesh.indices.insert(mesh.indices.end(), {base + a, base + b, base + c});
        mesh.materials.push_back(mat);
      };
      const int mode = prim.mode < 0 ? TINYGLTF_MODE_TRIANGLES : prim.mode;
      if (mode == TINYGLTF_MODE_TRIANGLES) {
        if (ind.size() % 3 != 0)
          throw Error(what + ": " + idx(ind.size()) + " indices do not make whole triangles");
        for (std::size_t i = 0; i + 2 < ind.size(); i += 3) emit(ind[i], ind[i + 1], ind[i + 2]);
      } else if (mode == TINYGLTF_MODE_TRIANGLE_STRIP) {
        for (std::size_t i = 0; i + 2 < ind.size(); ++i) emit(ind[i], ind[i + 1 + i % 2], ind[i + 2 - i % 2]);
      } else {  // fan
        for (std::size_t i = 0; i + 2 < ind.size(); ++i) emit(ind[i + 1], ind[i + 2], ind[0]);
      }
    }
    return mesh;
  }

  void add_light(std::size_t n) {
    const tinygltf::Node& node = m_.nodes[n];
    auto it = node.extensions.find("KHR_lights_punctual");
    if (it == node.extensions.end() || !it->second.IsObject()) return;
    const tinygltf::Value& ref = it->second.Get("light");
    if (!ref.IsInt()) return;
    const int li = ref.Get<int>();
    const std::string what = "node " + idx(n);
    if (li < 0 || static_cast<std::size_t>(li) >= m_.lights.size())
      throw Error(what + ": light " + std::to_string(li) + " does not exist (the file has " +
                  idx(m_.lights.size()) + " lights)");
    const tinygltf::Light& gl = m_.lights[li];
    const std::string lwhat = "light " + std::to_string(li);
    Light l;
    l.name = !gl.name.empty() ? gl.name : node.name;
    glm::dvec3 color(1.0);
    if (gl.color.size() == 3) color = {gl.color[0], gl.color[1], gl.color[2]};
    l.intensity = to_float(color * gl.intensity, lwhat + " intensity");
    const glm::dmat4& w = world_[n];
    if (gl.type == "point" || gl.type == "spot") {
      l.type = Light::Type::Point;
      l.position = to_float(glm::dvec3(w[3]), what + " light position");
    } else if (gl.type == "directional") {
      l.type = Light::Type::Directional;
      const glm::dvec3 d(w * glm::dvec4(0.0, 0.0, -1.0, 0.0));
      const double len = glm::length(d);
      if (!(len > 0.0) || !std::isfinite(len))
        throw Error(what + ": directional light has no direction (degenerate transform)");
      double scale = 1.0;  // splitray's own files keep the length of the direction vector
      if (const tinygltf::Value* s = splitray_extras(gl.extras, lwhat)) {
        for (const std::string& key : s->Keys()) {
          const std::string vwhat = lwhat + ": extras.splitray." + key;
          if (key != "direction_length")
            throw Error(lwhat + ": unknown key '" + key + "' in extras.splitray");
          scale = extras_number(s->Get(key), vwhat);
          if (!(scale > 0.0)) throw Error(vwhat + " must be positive");
        }
      }
      l.direction = to_float(d / len * scale, what + " light direction");
    } else {
      throw Error(lwhat + ": unknown type '" + gl.type + "' (expected point, spot or directional)");
    }
    scene_.lights.push_back(std::move(l));
  }

  void pick_camera() {
    for (int n : order_) {
      const tinygltf::Node& node = m_.nodes[n];
      if (node.camera < 0) continue;
      const std::string what = "node " + std::to_string(n);
      if (static_cast<std::size_t>(node.camera) >= m_.cameras.size())
        throw Error(what + ": camera " + std::to_string(node.camera) + " does not exist (the file has " +
                    idx(m_.cameras.size()) + " cameras)");
      const tinygltf::Camera& cam = m_.cameras[node.camera];
      if (cam.type != "perspective") continue;
      const std::string cwhat = "camera " + std::to_string(node.camera);
      const double yfov = cam.perspective.yfov;
      if (!(yfov > 0.0 && yfov < glm::pi<double>()))
        throw Error(cwhat + ": yfov " + std::to_string(yfov) + " is not between 0 and pi");
      const glm::dmat4& w = world_[n];
      const glm::dvec3 eye(w[3]);
      glm::dvec3 fwd(w * glm::dvec4(0, 0, -1, 0));
      glm::dvec3 up(w * glm::dvec4(0, 1, 0, 0));
      const double fl = glm::length(fwd), ul = glm::length(up);
      if (!(fl > 0.0) || !(ul > 0.0)) throw Error(what + ": camera transform is degenerate");
      fwd /= fl;
      up /= ul;
      double distance = 1.0;
      if (const tinygltf::Value* s = splitray_extras(cam.extras, cwhat)) {
        for (const std::string& key : s->Keys()) {
          const tinygltf::Value& v = s->Get(key);
          const std::string vwhat = cwhat + ": extras.splitray." + key;
          if (key == "target_distance") {
            distance = extras_number(v, vwhat);
            if (!(distance > 0.0)) throw Error(vwhat + " must be positive");
          } else if (key == "up") {
            const glm::dvec3 local(extras_vec3(v, vwhat));
            up = glm::dmat3(w) * local;
          } else {
            throw Error(cwhat + ": unknown key '" + key + "' in extras.splitray");
          }
        }
      }
      scene_.camera.eye = to_float(eye, what + " camera position");
      scene_.camera.target = to_float(eye + fwd * distance, what + " camera target");
      scene_.camera.up = to_float(up, what + " camera up");
      scene_.camera.fov_deg = static_cast<float>(glm::degrees(yfov));
      return;
    }
    // No camera: apply_look() frames the scene.
    scene_.camera_given = false;
  }

  void read_scene_extras() {
    scene_.background_given = false;
    const tinygltf::Value* s = nullptr;
    std::string what;
    if (scene_index_ >= 0) {
      what = "scene " + std::to_string(scene_index_);
      s = splitray_extras(m_.scenes[scene_index_].extras, what);
    }
    if (!s) {
      what = "asset";
      s = splitray_extras(m_.asset.extras, what);
    }
    if (!s) return;
    for (const std::string& key : s->Keys()) {
      const std::string vwhat = what + ": extras.splitray." + key;
      if (key == "ambient")
        scene_.ambient = extras_vec3(s->Get(key), vwhat);
      else if (key == "background") {
        scene_.background = extras_vec3(s->Get(key), vwhat);
        scene_.background_given = true;
      } else if (key == "sky_zenith") {
        if (!scene_.sky) scene_.sky = Sky{};
        scene_.sky->zenith = extras_vec3(s->Get(key), vwhat);
      } else if (key == "sky_up") {
        if (!scene_.sky) scene_.sky = Sky{};
        scene_.sky->up = extras_vec3(s->Get(key), vwhat);
        if (!(glm::length(scene_.sky->up) > 0.0f)) throw Error(vwhat + " must not be zero");
        scene_.sky->up = glm::normalize(scene_.sky->up);
      }
      else
        throw Error(what + ": unknown key '" + key + "' in extras.splitray");
    }
  }

  // A textureInfo inside an extension's object (tinygltf leaves those as plain values).
  static tinygltf::TextureInfo extension_texture(const tinygltf::Value& ext, const char* key, const std::string& what) {
    tinygltf::TextureInfo info;
    if (!ext.IsObject() || !ext.Has(key)) return info;
    const tinygltf::Value& v = ext.Get(key);
    if (!v.IsObject() || !v.Has("index") || !v.Get("index").IsInt())
      throw Error(what + ": " + key + " must be an object with an integer index");
    info.index = v.Get("index").GetNumberAsInt();
    if (v.Has("texCoord") && v.Get("texCoord").IsInt()) info.texCoord = v.Get("texCoord").GetNumberAsInt();
    if (v.Has("extensions") && v.Get("extensions").IsObject())
      for (const std::string& name : v.Get("extensions").Keys()) info.extensions[name] = v.Get("extensions").Get(name);
    return info;
  }

  // A material's texture: the image decoded (once per image and colour space) into the
  // scene's textures, with the sampler's wrap modes and KHR_texture_transform. An image
  // that is missing or cannot be decoded is a warning: the material's factor alone is used.
  template <class Info>
  TextureRef texture_ref(const Info& info, bool srgb, const std::string& what) {
    const int index = info.index, texcoord = info.texCoord;
    const tinygltf::ExtensionMap& ext = info.extensions;
    TextureRef ref;
    if (index < 0) return ref;
    if (static_cast<std::size_t>(index) >= m_.textures.size())
      throw Error(what + ": texture " + std::to_string(index) + " does not exist (the file has " +
                  idx(m_.textures.size()) + " textures)");
    const tinygltf::Texture& tex = m_.textures[index];
    if (tex.source < 0 || static_cast<std::size_t>(tex.source) >= m_.images.size()) {
      warn(what + ": texture " + std::to_string(index) + " has no image; using the factor alone");
      return ref;
    }
    const auto key = std::make_pair(tex.source, srgb);
    auto found = decoded_.find(key);
    if (found == decoded_.end()) {
      const tinygltf::Image& img = m_.images[tex.source];
      const std::string name = "image " + std::to_string(tex.source) + (img.uri.empty() || img.uri.rfind("data:", 0) == 0
                                                                          ? std::string()
                                                                          : " ('" + img.uri + "')");
      int slot = -1;
      const auto bytes = images_.bytes.find(tex.source);
      if (bytes == images_.bytes.end()) {
        warn(what + ": " + name + " " + why_unread(tex.source, img) + "; using the factor alone");
      } else {
        try {
          scene_.textures.push_back(decode_texture(bytes->second, name, srgb));
          slot = static_cast<int>(scene_.textures.size()) - 1;
        } catch (const Error& e) {
          warn(what + ": " + e.what() + "; using the factor alone");
        }
      }
      found = decoded_.emplace(key, slot).first;
    }
    if (found->second < 0) return ref;
    ref.image = found->second;
    ref.texcoord = texcoord;
    if (tex.sampler >= 0 && static_cast<std::size_t>(tex.sampler) < m_.samplers.size()) {
      const auto mode = [](int w) {
        return w == TINYGLTF_TEXTURE_WRAP_CLAMP_TO_EDGE     ? Wrap::Clamp
               : w == TINYGLTF_TEXTURE_WRAP_MIRRORED_REPEAT ? Wrap::Mirror
                                                            : Wrap::Repeat;
      };
      ref.wrap_s = mode(m_.samplers[tex.sampler].wrapS);
      ref.wrap_t = mode(m_.samplers[tex.sampler].wrapT);
    }
    if (const auto it = ext.find("KHR_texture_transform"); it != ext.end() && it->second.IsObject()) {
      const tinygltf::Value& t = it->second;
      auto vec2 = [&](const char* key, glm::vec2 fallback) {
        if (!t.Has(key)) return fallback;
        const tinygltf::Value& v = t.Get(key);
        if (!v.IsArray() || v.ArrayLen() != 2 || !v.Get(0).IsNumber() || !v.Get(1).IsNumber())
          throw Error(what + ": KHR_texture_transform '" + key + "' must be an array of 2 numbers");
        const glm::vec2 out(v.Get(0).GetNumberAsDouble(), v.Get(1).GetNumberAsDouble());
        if (!std::isfinite(out.x) || !std::isfinite(out.y))
          throw Error(what + ": KHR_texture_transform '" + key + "' is NaN or infinite");
        return out;
      };
      ref.offset = vec2("offset", ref.offset);
      ref.scale = vec2("scale", ref.scale);
      if (t.Has("rotation")) ref.rotation = extras_number(t.Get("rotation"), what + ": KHR_texture_transform rotation");
      if (t.Has("texCoord") && t.Get("texCoord").IsInt()) ref.texcoord = t.Get("texCoord").GetNumberAsInt();
    }
    if (ref.texcoord < 0 || ref.texcoord > 1) {
      warn(what + ": texture coordinate set " + std::to_string(ref.texcoord) + " (only 0 and 1 are read)");
      return TextureRef{};
    }
    return ref;
  }

  void warn(const std::string& line) { scene_.warnings.push_back(path_ + ": " + line); }

  // Why an image has no bytes: its view outside its buffer, its file refused, or not read.
  std::string why_unread(int index, const tinygltf::Image& img) const {
    if (const auto p = images_.problems.find(index); p != images_.problems.end()) return "was not read: " + p->second;
    // tinygltf joins the folder and the URI as they are: an absolute URI is looked for inside.
    const std::string name = img.uri.substr(std::min(img.uri.find_first_not_of('/'), img.uri.size()));
    if (const auto r = folder_.refused.find(name); r != folder_.refused.end()) return "was not read: " + r->second;
    return "could not be read";
  }

  const tinygltf::Model& m_;
  const ImageBytes& images_;
  const SceneFolder& folder_;
  std::string path_;
  std::map<std::pair<int, bool>, int> decoded_;  // (image, sRGB) -> scene texture, -1: failed
  SceneDesc scene_;
  std::vector<int> parent_;
  std::vector<char> reached_;
  std::vector<glm::dmat4> world_;
  std::vector<int> order_;  // depth-first visiting order
  std::vector<std::size_t> order_pos_, subtree_size_;
  std::map<int, Mesh> meshes_;
  std::optional<MaterialId> default_material_;
  int scene_index_ = -1;
};

SceneDesc load(const std::string& path) {
  GltfDocument d = read_document(path);
  std::vector<unsigned char>& bytes = d.bytes;
  const bool binary = d.binary;
  const std::string& text = d.text;

  tinygltf::TinyGLTF loader;
  tinygltf::Model model;
  ImageBytes images{.model = &model};
  loader.SetImageLoader(keep_image, &images);
  std::string base_dir = std::filesystem::path(path).parent_path().string();
  if (base_dir.empty()) base_dir = ".";
  SceneFolder folder{.folder = base_dir};
  loader.SetFsCallbacks({.FileExists = file_exists,
                         .ExpandFilePath = expand_file_path,
                         .ReadWholeFile = read_whole_file,
                         .WriteWholeFile = nullptr,
                         .user_data = &folder});
  std::string err, warn;  // warnings are not fatal
  bool ok;
  try {
    ok = binary ? loader.LoadBinaryFromMemory(&model, &err, &warn, bytes.data(),
                                              static_cast<unsigned int>(bytes.size()), base_dir)
                : loader.LoadASCIIFromString(&model, &err, &warn, text.data(),
                                             static_cast<unsigned int>(text.size()), base_dir);
  } catch (const std::bad_alloc&) {
    throw;
  } catch (const std::exception& e) {
    ok = false;
    err = e.what();
  }
  if (!ok) {
    std::string msg = one_line(err.empty() ? warn : err);
    for (const auto& [name, why] : folder.refused) msg += " (" + why + ")";
    throw Error(msg.empty() ? "cannot be parsed as glTF" : msg);
  }

  decode_meshopt_views(model);
  SceneDesc scene = Converter(model, images, folder, path).run();
  scene.validate();
  return scene;
}

}  // namespace

SceneDesc load_gltf(const std::string& path) {
  try {
    return load(path);
  } catch (const std::bad_alloc&) {
    throw Error(path + ": out of memory");
  } catch (const std::exception& e) {
    throw Error(path + ": " + one_line(e.what()));
  }
}

}  // namespace splitray
