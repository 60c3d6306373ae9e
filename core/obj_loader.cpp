// Wavefront OBJ (+ MTL) to SceneDesc. The mapping rules are documented in
// docs/scene_formats.md; every failure is one line: "PATH: what is wrong".

#include <tiny_obj_loader.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <new>
#include <optional>
#include <sstream>
#include <string>
#include <string_view>
#include <tuple>
#include <unordered_map>
#include <unordered_set>
#include <utility>
#include <vector>

#include "core/error.h"
#include "core/names.h"
#include "core/scene_desc.h"
#include "core/scene_io.h"
#include "core/scene_io.h"

namespace splitray {

namespace {

std::string trim(const std::string& s) {
  const char* ws = " \t\r\n";
  const auto b = s.find_first_not_of(ws);
  if (b == std::string::npos) return {};
  return s.substr(b, s.find_last_not_of(ws) - b + 1);
}

bool is_blank(char c) {
  return c == ' ' || c == '\t' || c == '\r';
}

// The OBJ reader turns what it cannot parse as a number ("nan", "inf") into 0 without a
// word, so vertex and normal lines are checked here first.
// Whether some "v" line has more than three numbers (the colour extension).
bool has_vertex_colors(const std::string& text) {
  std::size_t pos = 0;
  while (pos < text.size()) {
    const std::size_t end = std::min(text.find('\n', pos), text.size());
    if (end - pos > 2 && text[pos] == 'v' && (text[pos + 1] == ' ' || text[pos + 1] == '\t')) {
      int numbers = 0;
      bool in = false;
      for (std::size_t i = pos + 1; i < end; ++i) {
        const bool blank = is_blank(text[i]) || text[i] == '\r';
        if (!blank && !in) ++numbers;
        in = !blank;
      }
      if (numbers >= 6) return true;
    }
    pos = end + 1;
  }
  return false;
}

void check_vertex_lines(const std::string& text) {
  std::size_t line_no = 0;
  std::size_t pos = 0;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    std::string_view line(text.data() + pos, end - pos);
    pos = end + 1;
    ++line_no;

    std::size_t i = 0;
    while (i < line.size() && is_blank(line[i])) ++i;
    std::string_view kind;
    if (line.substr(i, 2) == "vn" && i + 2 < line.size() && is_blank(line[i + 2]))
      kind = "normal";
    else if (line.substr(i, 1) == "v" && i + 1 < line.size() && is_blank(line[i + 1]))
      kind = "vertex";
    else
      continue;
    i += kind == "normal" ? 2 : 1;

    int coords = 0;
    while (coords < 3) {
      while (i < line.size() && is_blank(line[i])) ++i;
      if (i >= line.size()) break;
      std::size_t j = i;
      while (j < line.size() && !is_blank(line[j])) ++j;
      std::string_view tok = line.substr(i, j - i);
      i = j;
      std::string_view num = tok;
      if (!num.empty() && num.front() == '+') num.remove_prefix(1);
      double v = 0.0;
      auto [ptr, ec] = std::from_chars(num.data(), num.data() + num.size(), v);
      if (ec != std::errc() || ptr != num.data() + num.size() || !std::isfinite(v)) {
        std::string shown(tok.substr(0, 40));
        for (char& c : shown)
          if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) c = '?';
        throw Error("line " + std::to_string(line_no) + ": " + std::string(kind) + " coordinate '" + shown +
                    "' is not a finite number (NaN, infinite or malformed)");
      }
      ++coords;
    }
    if (coords < 3)
      throw Error("line " + std::to_string(line_no) + ": " + std::string(kind) +
                  " has fewer than 3 coordinates");
  }
}

Material convert_material(const tinyobj::material_t& mt) {
  auto v3 = [](const tinyobj::real_t* a) { return glm::vec3(a[0], a[1], a[2]); };
  Material m;
  m.name = mt.name;
  const glm::vec3 kd = v3(mt.diffuse), ks = v3(mt.specular), tf = v3(mt.transmittance);
  const float d = std::clamp(static_cast<float>(mt.dissolve), 0.0f, 1.0f);
  m.diffuse = kd;
  m.specular = ks;
  m.shininess = std::clamp(static_cast<float>(mt.shininess), 1.0f, 10000.0f);
  m.ior = mt.ior > 1.0f ? static_cast<float>(mt.ior) : 1.5f;
  m.emission = v3(mt.emission);
  m.reflectance = glm::vec3(0.0f);
  m.transmission = glm::vec3(0.0f);
  switch (mt.illum) {
    case 4:
    case 6:
    case 7:
    case 9:  // glass
      if (d < 1.0f)
        m.transmission = glm::vec3(1.0f - d);
      else if (tf != glm::vec3(0.0f))
        m.transmission = tf;
      else
        m.transmission = glm::vec3(0.9f);
      break;
    case 3:
    case 5:
    case 8:  // mirror
      m.reflectance = ks;
      [[fallthrough]];
    default:  // 0, 1, 2 and the rest: dissolve makes the surface see-through, unbent
      if (d < 1.0f) {
        m.alpha_mode = AlphaMode::Blend;
        m.alpha = d;
      }
      break;
  }
  auto finite = [](const glm::vec3& v) {
    return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
  };
  if (!finite(m.diffuse) || !finite(m.specular) || !finite(m.reflectance) || !finite(m.transmission) ||
      !finite(m.emission) || !std::isfinite(m.ior) || !std::isfinite(m.shininess))
    throw Error("material '" + m.name + "' has a NaN or infinite value");
  return m;
}

// Names handed out so far; a taken name gets the first free ".1", ".2", ...

SceneDesc load(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) throw Error("cannot open file");
  std::string text;
  {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw Error("cannot open file");
    text.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    if (in.bad()) throw Error("cannot read file");
  }
  check_vertex_lines(text);

  // The material libraries through referenced_file(): in the OBJ's folder, regular files.
  const std::filesystem::path folder = std::filesystem::path(path).parent_path();
  std::vector<std::string> library_warnings;
  class Libraries : public tinyobj::MaterialReader {
   public:
    Libraries(const std::filesystem::path& folder, std::vector<std::string>& warnings)
        : folder_(folder), warnings_(warnings) {}
    bool operator()(const std::string& name, std::vector<tinyobj::material_t>* materials,
                    std::map<std::string, int>* names, std::string* warn, std::string* err) override {
      std::string file = name;
      std::replace(file.begin(), file.end(), '\\', '/');
      try {
        const std::vector<std::uint8_t> bytes = read_referenced_file(folder_, file);
        std::istringstream in(std::string(bytes.begin(), bytes.end()));
        tinyobj::LoadMtl(names, materials, &in, warn, err);
        return true;
      } catch (const Error& e) {
        warnings_.push_back(std::string("material library ") + e.what() + "; its materials are the default");
        return false;
      }
    }

   private:
    std::filesystem::path folder_;
    std::vector<std::string>& warnings_;
  } libraries(folder, library_warnings);
  tinyobj::attrib_t attrib;
  std::vector<tinyobj::shape_t> shapes;
  std::vector<tinyobj::material_t> materials;
  std::string warn, err;
  std::istringstream obj_in(text);
  // Triangulated; "v x y z r g b": colours, where every vertex has them.
  if (!tinyobj::LoadObj(&attrib, &shapes, &materials, &warn, &err, &obj_in, &libraries, true, true)) {
    const std::string msg = one_line(err);
    throw Error(msg.empty() ? "cannot be parsed as OBJ" : msg);
  }
  // Warnings (a missing material library, an unknown material name) are not fatal: the
  // faces concerned get the default material.

  const std::size_t nv = attrib.vertices.size() / 3;
  const std::size_t nn = attrib.normals.size() / 3;

  SceneDesc scene;
  for (const std::string& line : library_warnings) scene.warnings.push_back(path + ": " + line);
  // A map of the MTL: the image beside the OBJ (backslashes, as Windows writes them, read
  // as slashes), decoded once per file and colour space, with its -s, -o and -clamp.
  std::map<std::pair<std::string, bool>, int> decoded;  // -> scene texture, -1: failed
  auto texture_map = [&](const std::string& file_name, const tinyobj::texture_option_t& o, bool srgb,
                         const std::string& material, const char* fallback) {
    TextureRef ref;
    if (file_name.empty()) return ref;
    auto found = decoded.find({file_name, srgb});
    if (found == decoded.end()) {
      int slot = -1;
      std::string name = file_name;
      std::replace(name.begin(), name.end(), '\\', '/');
      try {
        scene.textures.push_back(decode_texture(read_referenced_file(folder, name), file_name, srgb));
        slot = static_cast<int>(scene.textures.size()) - 1;
      } catch (const Error& e) {
        scene.warnings.push_back(path + ": material '" + material + "': " + e.what() + "; using " + fallback +
                                 " alone");
      }
      found = decoded.emplace(std::make_pair(file_name, srgb), slot).first;
    }
    if (found->second < 0) return ref;
    ref.image = found->second;
    ref.scale = {static_cast<float>(o.scale[0]), static_cast<float>(o.scale[1])};
    ref.offset = {static_cast<float>(o.origin_offset[0]), static_cast<float>(o.origin_offset[1])};
    if (o.clamp) ref.wrap_s = ref.wrap_t = Wrap::Clamp;
    return ref;
  };
  std::map<std::pair<std::size_t, float>, int> bump_maps;  // height map and -bm: its normal map
  for (const tinyobj::material_t& mt : materials) {
    Material mat = convert_material(mt);
    mat.base_color_texture = texture_map(mt.diffuse_texname, mt.diffuse_texopt, true, mt.name, "Kd");
    mat.emissive_texture = texture_map(mt.emissive_texname, mt.emissive_texopt, true, mt.name, "Ke");
    mat.specular_texture = texture_map(mt.specular_texname, mt.specular_texopt, true, mt.name, "Ks");
    mat.shininess_texture = texture_map(mt.specular_highlight_texname, mt.specular_highlight_texopt, false, mt.name, "Ns");
    mat.alpha_texture = texture_map(mt.alpha_texname, mt.alpha_texopt, false, mt.name, "d");
    // map_d cuts the surface as a dissolve does.
    if (mat.alpha_texture.present() && mat.alpha_mode == AlphaMode::Opaque) {
      mat.alpha_mode = AlphaMode::Blend;
      mat.alpha = std::clamp(static_cast<float>(mt.dissolve), 0.0f, 1.0f);
    }
    // norm: a tangent-space normal map; else bump (a height map), made into one.
    mat.normal_texture = texture_map(mt.normal_texname, mt.normal_texopt, false, mt.name, "the mesh's normal");
    if (!mat.normal_texture.present()) {
      mat.normal_texture = texture_map(mt.bump_texname, mt.bump_texopt, false, mt.name, "the mesh's normal");
      if (mat.normal_texture.present()) {
        const auto slot = static_cast<std::size_t>(mat.normal_texture.image);
        const float bm = static_cast<float>(mt.bump_texopt.bump_multiplier);
        const auto key = std::make_pair(slot, std::isfinite(bm) ? bm : 1.0f);  // one normal map for each
        auto found = bump_maps.find(key);
        if (found == bump_maps.end()) {
          scene.textures.push_back(normal_map_from_heights(*scene.textures[slot], key.second));
          found = bump_maps.emplace(key, static_cast<int>(scene.textures.size()) - 1).first;
        }
        mat.normal_texture.image = found->second;
      }
    }
    scene.materials.push_back(std::move(mat));
  }
  const std::size_t obj_materials = scene.materials.size();
  std::optional<MaterialId> default_material;

  NameSet names;
  for (std::size_t s = 0; s < shapes.size(); ++s) {
    const tinyobj::shape_t& shape = shapes[s];
    const tinyobj::mesh_t& m = shape.mesh;
    const std::string raw_name = trim(shape.name);
    const std::string what = "shape " + std::to_string(s) + (raw_name.empty() ? "" : " ('" + raw_name + "')");
    if (m.indices.empty()) continue;
    for (unsigned char fv : m.num_face_vertices)
      if (fv != 3) throw Error(what + ": a face was not triangulated");
    if (m.indices.size() != 3 * m.num_face_vertices.size() ||
        m.material_ids.size() != m.num_face_vertices.size())
      throw Error(what + ": inconsistent face data");

    bool with_normals = true, with_uv = true;
    const std::size_t nt = attrib.texcoords.size() / 2;
    for (const tinyobj::index_t& ix : m.indices) {
      with_uv = with_uv && ix.texcoord_index >= 0 && static_cast<std::size_t>(ix.texcoord_index) < nt;
      // Relative (negative) indices are already resolved; below 0 they reached before the first.
      if (ix.vertex_index < 0)
        throw Error(what + ": a relative face vertex index is out of range (before the first of " +
                    std::to_string(nv) + " vertices)");
      if (static_cast<std::size_t>(ix.vertex_index) >= nv)
        throw Error(what + ": face vertex index " + std::to_string(ix.vertex_index + 1) + " out of range (" +
                    std::to_string(nv) + " vertices)");
      if (ix.normal_index < -1)
        throw Error(what + ": a relative face normal index is out of range (before the first of " +
                    std::to_string(nn) + " normals)");
      if (ix.normal_index >= 0 && static_cast<std::size_t>(ix.normal_index) >= nn)
        throw Error(what + ": face normal index " + std::to_string(ix.normal_index + 1) + " out of range (" +
                    std::to_string(nn) + " normals)");
      with_normals = with_normals && ix.normal_index >= 0;
    }

    // The shape's own vertices, in order of first use.
    Mesh mesh;
    // Colours only where the file gave every vertex one (tinyobj fills in white otherwise).
    const bool with_colors = attrib.colors.size() == attrib.vertices.size() && has_vertex_colors(text);
    std::map<std::tuple<int, int, int>, std::uint32_t> remap;
    for (const tinyobj::index_t& ix : m.indices) {
      const auto key = std::make_tuple(ix.vertex_index, with_normals ? ix.normal_index : -1,
                                       with_uv ? ix.texcoord_index : -1);
      auto [it, inserted] = remap.emplace(key, static_cast<std::uint32_t>(mesh.positions.size()));
      if (inserted) {
        const auto* p = &attrib.vertices[3 * static_cast<std::size_t>(ix.vertex_index)];
        mesh.positions.emplace_back(p[0], p[1], p[2]);
        if (with_normals) {
          const auto* n = &attrib.normals[3 * static_cast<std::size_t>(ix.normal_index)];
          mesh.normals.emplace_back(n[0], n[1], n[2]);
        }
        if (with_uv) {
          // OBJ's v goes up from the image's bottom; splitray's (as glTF's) down from its top.
          const auto* t = &attrib.texcoords[2 * static_cast<std::size_t>(ix.texcoord_index)];
          mesh.uv0.emplace_back(t[0], 1.0f - t[1]);
        }
        if (with_colors) {
          const auto* c = &attrib.colors[3 * static_cast<std::size_t>(ix.vertex_index)];
          mesh.colors.emplace_back(c[0], c[1], c[2]);
        }
      }
      mesh.indices.push_back(it->second);
    }
    for (int mid : m.material_ids) {
      if (mid >= 0 && static_cast<std::size_t>(mid) < obj_materials) {
        mesh.materials.push_back(static_cast<MaterialId>(mid));
      } else {
        if (!default_material) {
          Material d;
          d.name = "default";
          default_material = scene.add_material(d);
        }
        mesh.materials.push_back(*default_material);
      }
    }

    ObjectDesc o;
    o.name = names.take(raw_name.empty() ? "shape" + std::to_string(s) : raw_name);
    o.mesh = std::move(mesh);
    scene.objects.push_back(std::move(o));
  }
  if (scene.objects.empty()) throw Error("contains no triangles");

  // OBJ has no camera, lights, background or up axis: apply_look() decides them.
  scene.camera_given = false;
  scene.background_given = false;
  scene.up_given = false;

  scene.validate();
  return scene;
}

}  // namespace

SceneDesc load_obj(const std::string& path) {
  try {
    return load(path);
  } catch (const std::bad_alloc&) {
    throw Error(path + ": out of memory");
  } catch (const std::exception& e) {
    throw Error(path + ": " + one_line(e.what()));
  }
}

}  // namespace splitray
