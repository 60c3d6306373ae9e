// glTF 2.0 (.gltf / .glb) to SceneDesc. The mapping rules are documented in
// docs/scene_formats.md; every failure is one line: "PATH: what is wrong".
//
// The file goes through three stages: a structural check of its JSON (tinygltf skips
// members of the wrong type without a word), tinygltf for the buffers, and the
// conversion, which checks every index, offset, stride and count before reading.

#include <tiny_gltf.h>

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

#include "error.h"
#include "gltf_draco.h"
#include "gltf_meshopt.h"
#include "pbr.h"
#include "scene_desc.h"
#include "scene_io.h"

namespace splitray {

namespace {

using nlohmann::json;

std::string idx(std::size_t i) {
  return std::to_string(i);
}

// ---------------------------------------------------------------------------------------
// Structural check of the JSON document.

constexpr int kMaxJsonDepth = 256;

// Deeply nested JSON would exhaust the stack of recursive consumers; reject it up front.
void check_json_depth(const std::string& text) {
  int depth = 0;
  bool in_string = false, escaped = false;
  for (char c : text) {
    if (in_string) {
      if (escaped)
        escaped = false;
      else if (c == '\\')
        escaped = true;
      else if (c == '"')
        in_string = false;
      continue;
    }
    if (c == '"')
      in_string = true;
    else if (c == '[' || c == '{') {
      if (++depth > kMaxJsonDepth)
        throw Error("JSON is nested more than " + idx(kMaxJsonDepth) + " levels deep");
    } else if (c == ']' || c == '}')
      --depth;
  }
}

bool is_index(const json& v) {
  if (v.is_number_unsigned()) return v.get<std::uint64_t>() <= static_cast<std::uint64_t>(INT32_MAX);
  if (v.is_number_integer()) {
    auto i = v.get<std::int64_t>();
    return i >= 0 && i <= INT32_MAX;
  }
  return false;
}

bool is_uint(const json& v) {
  return v.is_number_unsigned() || (v.is_number_integer() && v.get<std::int64_t>() >= 0);
}

constexpr const char* kGltf1 = "is glTF 1.0, which is not supported: splitray reads glTF 2.0 (convert the file to 2.0)";

class JsonChecker {
 public:
  explicit JsonChecker(const json& doc) : doc_(doc) {}

  void run() {
    if (!doc_.is_object()) throw Error("the JSON root is not an object");
    const json& d = doc_;
    refuse_gltf1(d);
    req_object(d, "asset", "");
    if (const json* a = member(d, "asset")) req_string(*a, "version", "asset");
    opt_index(d, "scene", "");
    opt_string_array(d, "extensionsUsed");
    opt_string_array(d, "extensionsRequired");
    opt_object(d, "extensions", "");

    for_each(d, "scenes", [&](const json& o, const std::string& ctx) {
      opt_index_array(o, "nodes", ctx);
      opt_string(o, "name", ctx);
    });
    for_each(d, "nodes", [&](const json& o, const std::string& ctx) { check_node(o, ctx); });
    for_each(d, "meshes", [&](const json& o, const std::string& ctx) { check_mesh(o, ctx); });
    for_each(d, "accessors", [&](const json& o, const std::string& ctx) { check_accessor(o, ctx); });
    for_each(d, "bufferViews", [&](const json& o, const std::string& ctx) {
      req_index(o, "buffer", ctx);
      opt_uint(o, "byteOffset", ctx);
      req_uint(o, "byteLength", ctx);
      opt_uint(o, "byteStride", ctx);
      opt_uint(o, "target", ctx);
    });
    for_each(d, "buffers", [&](const json& o, const std::string& ctx) {
      req_uint(o, "byteLength", ctx);
      opt_string(o, "uri", ctx);
    });
    for_each(d, "materials", [&](const json& o, const std::string& ctx) { check_material(o, ctx); });
    for_each(d, "cameras", [&](const json& o, const std::string& ctx) { check_camera(o, ctx); });
    for (const char* key : {"images", "textures", "samplers", "skins", "animations"})
      for_each(d, key, [](const json&, const std::string&) {});

    if (const json* ext = member(d, "extensions")) {
      if (const json* lp = member(*ext, "KHR_lights_punctual")) {
        const std::string ctx = "extension KHR_lights_punctual";
        if (!lp->is_object()) throw Error(ctx + " must be an object");
        if (const json* lights = member(*lp, "lights")) {
          if (!lights->is_array()) throw Error(ctx + ": 'lights' must be an array of objects");
          for (std::size_t i = 0; i < lights->size(); ++i) {
            const json& l = (*lights)[i];
            const std::string lctx = "light " + idx(i);
            if (!l.is_object()) throw Error(lctx + " is not a JSON object");
            req_string(l, "type", lctx);
            opt_string(l, "name", lctx);
            opt_number_array(l, "color", lctx, 3);
            opt_number(l, "intensity", lctx);
            opt_number(l, "range", lctx);
            opt_object(l, "spot", lctx);
          }
        }
      }
    }
  }

 private:
  static const json* member(const json& o, const char* key) {
    if (!o.is_object()) return nullptr;
    auto it = o.find(key);
    return it == o.end() ? nullptr : &*it;
  }
  [[noreturn]] static void bad(const std::string& ctx, const char* key, const char* what) {
    throw Error((ctx.empty() ? "" : ctx + ": ") + "'" + key + "' must be " + what);
  }
  static std::string where(const std::string& ctx) { return ctx.empty() ? "" : ctx + ": "; }
  template <class F>
  void for_each(const json& d, const char* key, F&& f) {
    const json* arr = member(d, key);
    if (!arr) return;
    if (!arr->is_array()) throw Error(std::string("'") + key + "' must be an array of objects");
    std::string singular = key;
    if (singular == "bufferViews")
      singular = "buffer view";
    else if (singular == "meshes")
      singular = "mesh";
    else if (singular.back() == 's')
      singular.pop_back();
    for (std::size_t i = 0; i < arr->size(); ++i) {
      const std::string ctx = singular + " " + idx(i);
      if (!(*arr)[i].is_object()) throw Error(ctx + " is not a JSON object");
      f((*arr)[i], ctx);
    }
  }
  static void opt_index(const json& o, const char* key, const std::string& ctx) {
    if (const json* v = member(o, key); v && !is_index(*v))
      bad(ctx, key, "an index (a non-negative integer)");
  }
  static void req_index(const json& o, const char* key, const std::string& ctx) {
    if (!member(o, key)) throw Error(where(ctx) + "'" + key + "' is missing");
    opt_index(o, key, ctx);
  }
  static void opt_uint(const json& o, const char* key, const std::string& ctx) {
    if (const json* v = member(o, key); v && !is_uint(*v)) bad(ctx, key, "a non-negative integer");
  }
  static void req_uint(const json& o, const char* key, const std::string& ctx) {
    if (!member(o, key)) throw Error(where(ctx) + "'" + key + "' is missing");
    opt_uint(o, key, ctx);
  }
  static void opt_integer(const json& o, const char* key, const std::string& ctx) {
    if (const json* v = member(o, key); v && !v->is_number_integer()) bad(ctx, key, "an integer");
  }
  static void opt_number(const json& o, const char* key, const std::string& ctx) {
    if (const json* v = member(o, key); v && !v->is_number()) bad(ctx, key, "a number");
  }
  static void req_number(const json& o, const char* key, const std::string& ctx) {
    if (!member(o, key)) throw Error(where(ctx) + "'" + key + "' is missing");
    opt_number(o, key, ctx);
  }
  static void opt_string(const json& o, const char* key, const std::string& ctx) {
    if (const json* v = member(o, key); v && !v->is_string()) bad(ctx, key, "a string");
  }
  static void req_string(const json& o, const char* key, const std::string& ctx) {
    if (!member(o, key)) throw Error(where(ctx) + "'" + key + "' is missing");
    opt_string(o, key, ctx);
  }
  static void opt_bool(const json& o, const char* key, const std::string& ctx) {
    if (const json* v = member(o, key); v && !v->is_boolean()) bad(ctx, key, "true or false");
  }
  static void opt_object(const json& o, const char* key, const std::string& ctx) {
    if (const json* v = member(o, key); v && !v->is_object()) bad(ctx, key, "an object");
  }
  static void req_object(const json& o, const char* key, const std::string& ctx) {
    if (!member(o, key)) throw Error(where(ctx) + "'" + key + "' is missing");
    opt_object(o, key, ctx);
  }
  static void opt_number_array(const json& o, const char* key, const std::string& ctx, std::size_t n) {
    const json* v = member(o, key);
    if (!v) return;
    bool ok = v->is_array() && (n == 0 || v->size() == n) &&
              std::all_of(v->begin(), v->end(), [](const json& e) { return e.is_number(); });
    if (!ok) {
      if (n == 0) bad(ctx, key, "an array of numbers");
      throw Error(ctx + ": '" + key + "' must be an array of " + idx(n) + " numbers");
    }
  }
  static void opt_index_array(const json& o, const char* key, const std::string& ctx) {
    const json* v = member(o, key);
    if (v && !(v->is_array() && std::all_of(v->begin(), v->end(), is_index)))
      bad(ctx, key, "an array of indices (non-negative integers)");
  }
  static void opt_string_array(const json& o, const char* key) {
    const json* v = member(o, key);
    if (v &&
        !(v->is_array() && std::all_of(v->begin(), v->end(), [](const json& e) { return e.is_string(); })))
      throw Error(std::string("'") + key + "' must be an array of strings");
  }

  void check_node(const json& o, const std::string& ctx) {
    opt_string(o, "name", ctx);
    opt_index(o, "mesh", ctx);
    opt_index(o, "camera", ctx);
    opt_index(o, "skin", ctx);
    opt_index_array(o, "children", ctx);
    opt_number_array(o, "matrix", ctx, 16);
    opt_number_array(o, "translation", ctx, 3);
    opt_number_array(o, "rotation", ctx, 4);
    opt_number_array(o, "scale", ctx, 3);
    opt_number_array(o, "weights", ctx, 0);
    opt_object(o, "extensions", ctx);
    if (const json* ext = member(o, "extensions")) {
      if (const json* lp = member(*ext, "KHR_lights_punctual")) {
        if (!lp->is_object()) throw Error(ctx + ": extension KHR_lights_punctual must be an object");
        req_index(*lp, "light", ctx + ": extension KHR_lights_punctual");
      }
    }
  }

  void check_mesh(const json& o, const std::string& ctx) {
    opt_string(o, "name", ctx);
    const json* prims = member(o, "primitives");
    if (!prims) throw Error(ctx + ": 'primitives' is missing");
    if (!prims->is_array()) bad(ctx, "primitives", "an array of objects");
    for (std::size_t i = 0; i < prims->size(); ++i) {
      const json& p = (*prims)[i];
      const std::string pctx = ctx + " primitive " + idx(i);
      if (!p.is_object()) throw Error(pctx + " is not a JSON object");
      const json* attrs = member(p, "attributes");
      if (!attrs) throw Error(pctx + ": 'attributes' is missing");
      if (!attrs->is_object() || !std::all_of(attrs->begin(), attrs->end(), is_index))
        bad(pctx, "attributes", "an object of accessor indices");
      opt_index(p, "indices", pctx);
      opt_index(p, "material", pctx);
      const std::size_t n_acc = count_of("accessors");
      for (const auto& [semantic, a] : attrs->items())
        if (a.get<std::int64_t>() >= static_cast<std::int64_t>(n_acc))
          throw Error(pctx + ": " + semantic + " accessor " + a.dump() + " does not exist (the file has " +
                      idx(n_acc) + " accessors)");
      if (const json* ind = member(p, "indices");
          ind && ind->get<std::int64_t>() >= static_cast<std::int64_t>(n_acc))
        throw Error(pctx + ": indices accessor " + ind->dump() + " does not exist (the file has " +
                    idx(n_acc) + " accessors)");
      opt_integer(p, "mode", pctx);
      if (const json* t = member(p, "targets"); t && !t->is_array()) bad(pctx, "targets", "an array");
    }
  }

  void check_accessor(const json& o, const std::string& ctx) {
    opt_index(o, "bufferView", ctx);
    opt_uint(o, "byteOffset", ctx);
    if (!member(o, "componentType")) throw Error(ctx + ": 'componentType' is missing");
    opt_integer(o, "componentType", ctx);
    req_uint(o, "count", ctx);
    req_string(o, "type", ctx);
    opt_bool(o, "normalized", ctx);
    opt_number_array(o, "min", ctx, 0);
    opt_number_array(o, "max", ctx, 0);
    opt_object(o, "sparse", ctx);
    opt_string(o, "name", ctx);
  }

  void check_material(const json& o, const std::string& ctx) {
    opt_string(o, "name", ctx);
    opt_number_array(o, "emissiveFactor", ctx, 3);
    opt_object(o, "pbrMetallicRoughness", ctx);
    if (const json* pbr = member(o, "pbrMetallicRoughness")) {
      const std::string pctx = ctx + " pbrMetallicRoughness";
      opt_number_array(*pbr, "baseColorFactor", pctx, 4);
      opt_number(*pbr, "metallicFactor", pctx);
      opt_number(*pbr, "roughnessFactor", pctx);
    }
    opt_object(o, "extensions", ctx);
    if (const json* ext = member(o, "extensions")) {
      const std::pair<const char*, const char*> known[] = {
          {"KHR_materials_transmission", "transmissionFactor"},
          {"KHR_materials_clearcoat", "clearcoatFactor"},
          {"KHR_materials_clearcoat", "clearcoatRoughnessFactor"},
          {"KHR_materials_ior", "ior"},
          {"KHR_materials_emissive_strength", "emissiveStrength"},
          {"KHR_materials_specular", "specularFactor"}};
      for (const auto& [name, key] : known) {
        if (const json* e = member(*ext, name)) {
          const std::string ectx = ctx + ": extension " + name;
          if (!e->is_object()) throw Error(ectx + " must be an object");
          opt_number(*e, key, ectx);
        }
      }
      if (const json* e = member(*ext, "KHR_materials_specular"))
        opt_number_array(*e, "specularColorFactor", ctx + ": extension KHR_materials_specular", 3);
    }
  }

  // glTF 1.0 names its objects in dictionaries ("scene": "defaultScene") and may say
  // "version": 1 or "1.0.1"; say that, not what its first 2.0-shaped check would find.
  static void refuse_gltf1(const json& d) {
    bool v1 = false;
    if (const auto s = d.find("scene"); s != d.end() && s->is_string()) v1 = true;
    if (const auto a = d.find("asset"); a != d.end() && a->is_object())
      if (const auto v = a->find("version"); v != a->end())
        v1 = v1 || v->is_number() || (v->is_string() && v->get<std::string>().rfind("1.", 0) == 0);
    if (v1) throw Error(kGltf1);
  }

  void check_camera(const json& o, const std::string& ctx) {
    req_string(o, "type", ctx);
    opt_string(o, "name", ctx);
    opt_object(o, "perspective", ctx);
    opt_object(o, "orthographic", ctx);
    if (const json* p = member(o, "perspective")) {
      const std::string pctx = ctx + " perspective";
      req_number(*p, "yfov", pctx);
      req_number(*p, "znear", pctx);
      opt_number(*p, "aspectRatio", pctx);
      opt_number(*p, "zfar", pctx);
    }
  }

  std::size_t count_of(const char* key) const {
    const json* arr = member(doc_, key);
    return arr && arr->is_array() ? arr->size() : 0;
  }

  const json& doc_;
};

const char* const kSupportedRequired[] = {"KHR_draco_mesh_compression", "EXT_meshopt_compression", "KHR_lights_punctual",
                                          "KHR_materials_clearcoat", "KHR_materials_transmission",
                                          "KHR_materials_ior",
                                          "KHR_materials_emissive_strength", "KHR_materials_specular",
                                          "KHR_texture_transform"};

// ---------------------------------------------------------------------------------------
// Reading the file.

std::vector<unsigned char> read_file(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) throw Error("cannot open file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("cannot open file");
  std::vector<unsigned char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw Error("cannot read file");
  return bytes;
}

std::uint32_t read_u32(const unsigned char* p) {
  std::uint32_t v;
  std::memcpy(&v, p, 4);
  return v;  // GLB is little-endian, as are the targets we build for
}

bool is_glb(const std::vector<unsigned char>& bytes) {
  return bytes.size() >= 4 && std::memcmp(bytes.data(), "glTF", 4) == 0;
}

// The JSON chunk of a GLB container.
std::string glb_json(const std::vector<unsigned char>& bytes) {
  if (bytes.size() < 20) throw Error("GLB file is truncated (no JSON chunk)");
  const std::uint32_t version = read_u32(bytes.data() + 4);
  const std::uint32_t length = read_u32(bytes.data() + 8);
  if (version == 1) throw Error(kGltf1);
  if (version != 2) throw Error("GLB version " + idx(version) + " is not supported (expected 2)");
  if (length > bytes.size())
    throw Error("GLB header says " + idx(length) + " bytes, but the file has " + idx(bytes.size()));
  const std::uint32_t chunk_length = read_u32(bytes.data() + 12);
  const std::uint32_t chunk_type = read_u32(bytes.data() + 16);
  if (chunk_type != 0x4E4F534Au) throw Error("GLB file does not start with a JSON chunk");
  if (length < 20 || chunk_length > length - 20)
    throw Error("GLB JSON chunk reaches past the end of the file");
  return std::string(reinterpret_cast<const char*>(bytes.data() + 20), chunk_length);
}

// tinygltf hands over each image's bytes (from a data URI, a GLB buffer view or a file
// beside the glTF); they are decoded later, once a material says whether they are sRGB.
using ImageBytes = std::map<int, std::vector<unsigned char>>;
bool keep_image(tinygltf::Image*, const int index, std::string*, std::string*, int, int, const unsigned char* bytes,
                int size, void* user) {
  if (bytes && size > 0) (*static_cast<ImageBytes*>(user))[index].assign(bytes, bytes + size);
  return true;  // a missing or broken image is a warning later, not a failed load
}

// ---------------------------------------------------------------------------------------
// Conversion.

bool finite_mat(const glm::dmat4& m) {
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r)
      if (!std::isfinite(m[c][r])) return false;
  return true;
}

glm::vec3 to_float(const glm::dvec3& v, const std::string& what) {
  glm::vec3 f(v);
  if (!std::isfinite(f.x) || !std::isfinite(f.y) || !std::isfinite(f.z))
    throw Error(what + " is NaN or infinite");
  return f;
}

// Names handed out so far; a taken name gets the first free ".1", ".2", ...
class NameSet {
 public:
  std::string take(const std::string& base) {
    if (used_.insert(base).second) return base;
    std::size_t& k = next_[base];  // suffixes below k are known to be taken
    for (k = std::max<std::size_t>(k, 1);; ++k) {
      std::string candidate = base + "." + idx(k);
      if (used_.insert(candidate).second) return candidate;
    }
  }

 private:
  std::unordered_set<std::string> used_;
  std::unordered_map<std::string, std::size_t> next_;
};

// Limits that keep a small malicious file from asking for unbounded memory.
constexpr std::size_t kMaxTriangles = std::size_t{1} << 28;
constexpr std::size_t kMaxGroupEntries = std::size_t{1} << 26;

// A number, or three numbers, from an extras value.
glm::vec3 extras_vec3(const tinygltf::Value& v, const std::string& what) {
  glm::dvec3 d;
  if (v.IsNumber()) {
    d = glm::dvec3(v.GetNumberAsDouble());
  } else if (v.IsArray() && v.ArrayLen() == 3 && v.Get(0).IsNumber() && v.Get(1).IsNumber() &&
             v.Get(2).IsNumber()) {
    d = {v.Get(0).GetNumberAsDouble(), v.Get(1).GetNumberAsDouble(), v.Get(2).GetNumberAsDouble()};
  } else {
    throw Error(what + " must be a number or an array of 3 numbers");
  }
  return to_float(d, what);
}

float extras_number(const tinygltf::Value& v, const std::string& what) {
  if (!v.IsNumber()) throw Error(what + " must be a number");
  float f = static_cast<float>(v.GetNumberAsDouble());
  if (!std::isfinite(f)) throw Error(what + " is NaN or infinite");
  return f;
}

// extras.splitray of some glTF object, or nullptr.
const tinygltf::Value* splitray_extras(const tinygltf::Value& extras, const std::string& what) {
  if (!extras.IsObject() || !extras.Has("splitray")) return nullptr;
  const tinygltf::Value& s = extras.Get("splitray");
  if (!s.IsObject()) throw Error(what + ": extras.splitray must be an object");
  return &s;
}

double ext_number(const tinygltf::ExtensionMap& ext, const char* name, const char* key, double fallback) {
  auto it = ext.find(name);
  if (it == ext.end() || !it->second.IsObject() || !it->second.Has(key)) return fallback;
  const tinygltf::Value& v = it->second.Get(key);
  return v.IsNumber() ? v.GetNumberAsDouble() : fallback;
}

Material convert_material(const tinygltf::Material& gm, std::size_t index) {
  const std::string what = "material " + idx(index);
  Material m;
  m.name = gm.name;
  const auto& pbr = gm.pbrMetallicRoughness;
  glm::dvec3 base(1.0);
  if (pbr.baseColorFactor.size() >= 3)
    base = {pbr.baseColorFactor[0], pbr.baseColorFactor[1], pbr.baseColorFactor[2]};
  const double metal = std::clamp(pbr.metallicFactor, 0.0, 1.0);
  const double rough = std::clamp(pbr.roughnessFactor, 0.0, 1.0);
  const double t = std::clamp(
      ext_number(gm.extensions, "KHR_materials_transmission", "transmissionFactor", 0.0), 0.0, 1.0);
  double ior = ext_number(gm.extensions, "KHR_materials_ior", "ior", 1.5);
  if (!(ior > 0.0)) ior = 1.5;
  const double strength =
      ext_number(gm.extensions, "KHR_materials_emissive_strength", "emissiveStrength", 1.0);
  glm::dvec3 emissive(0.0);
  if (gm.emissiveFactor.size() >= 3)
    emissive = {gm.emissiveFactor[0], gm.emissiveFactor[1], gm.emissiveFactor[2]};

  const WhittedColours<double> w = whitted_from_pbr(base, metal, rough, t);
  m.diffuse = to_float(w.diffuse, what + " diffuse colour");
  m.specular = to_float(w.specular, what + " specular colour");
  m.shininess = static_cast<float>(w.shininess);
  m.reflectance = to_float(w.reflectance, what + " reflectance");
  m.transmission = to_float(w.transmission, what + " transmission");
  // Kept for a metallic-roughness texture, which changes m and r per hit.
  m.pbr = PbrFactors{to_float(base, what + " base colour"), static_cast<float>(metal), static_cast<float>(rough),
                     static_cast<float>(t)};
  m.ior = static_cast<float>(ior);
  if (!std::isfinite(m.ior)) throw Error(what + " ior is NaN or infinite");
  m.emission = to_float(emissive * strength, what + " emission");
  m.metallic = static_cast<float>(metal);
  // KHR_materials_specular: the dielectric's F0 from the ior, coloured and weighted.
  glm::dvec3 spec_color(1.0);
  if (auto it = gm.extensions.find("KHR_materials_specular"); it != gm.extensions.end() && it->second.IsObject() &&
                                                              it->second.Has("specularColorFactor")) {
    const tinygltf::Value& c = it->second.Get("specularColorFactor");
    for (int k = 0; k < 3; ++k) spec_color[k] = c.Get(k).GetNumberAsDouble();
  }
  m.pbr->specular_color = to_float(glm::max(spec_color, 0.0) * f0_of_ior(ior), what + " specularColorFactor");
  m.pbr->specular = static_cast<float>(
      std::clamp(ext_number(gm.extensions, "KHR_materials_specular", "specularFactor", 1.0), 0.0, 1.0));
  if (m.pbr->specular_color != glm::vec3(0.04f) || m.pbr->specular != 1.0f) {
    const WhittedColours<double> ws = whitted_from_pbr(
        base, metal, rough, t, dielectric_f0(glm::dvec3(m.pbr->specular_color), double(m.pbr->specular)));
    m.specular = to_float(ws.specular, what + " specular colour");
    m.reflectance = to_float(ws.reflectance, what + " reflectance");
  }
  // A clear coat mirrors where it is smooth, as the metals' rule has it.
  const double coat = std::clamp(ext_number(gm.extensions, "KHR_materials_clearcoat", "clearcoatFactor", 0.0), 0.0, 1.0);
  const double coat_rough =
      std::clamp(ext_number(gm.extensions, "KHR_materials_clearcoat", "clearcoatRoughnessFactor", 0.0), 0.0, 1.0);
  m.clearcoat = static_cast<float>(coat_rough < 0.1 ? coat * (1.0 - coat_rough / 0.1) : 0.0);

  if (const tinygltf::Value* s = splitray_extras(gm.extras, what)) {
    // Exact parameters: the textures' metal tint and a coat only where they say so too.
    m.metallic = 0.0f;
    m.clearcoat = 0.0f;
    m.pbr.reset();
    for (const std::string& key : s->Keys()) {
      const tinygltf::Value& v = s->Get(key);
      const std::string vwhat = what + ": extras.splitray." + key;
      if (key == "diffuse")
        m.diffuse = extras_vec3(v, vwhat);
      else if (key == "specular")
        m.specular = extras_vec3(v, vwhat);
      else if (key == "shininess")
        m.shininess = extras_number(v, vwhat);
      else if (key == "reflectance")
        m.reflectance = extras_vec3(v, vwhat);
      else if (key == "transmission")
        m.transmission = extras_vec3(v, vwhat);
      else if (key == "ior")
        m.ior = extras_number(v, vwhat);
      else if (key == "emission")
        m.emission = extras_vec3(v, vwhat);
      else if (key == "metallic")
        m.metallic = std::clamp(extras_number(v, vwhat), 0.0f, 1.0f);
      else if (key == "clearcoat")
        m.clearcoat = std::clamp(extras_number(v, vwhat), 0.0f, 1.0f);
      else
        throw Error(what + ": unknown key '" + key + "' in extras.splitray");
    }
  }
  return m;
}

// A checked view of an accessor's elements.
struct AccessorView {
  const unsigned char* data = nullptr;
  std::size_t count = 0;
  std::size_t stride = 0;
  int component_type = 0;
  int components = 0;
};

const tinygltf::Accessor& accessor_at(const tinygltf::Model& model, int a) {
  if (a < 0 || static_cast<std::size_t>(a) >= model.accessors.size())
    throw Error("accessor " + std::to_string(a) + " does not exist (the file has " +
                idx(model.accessors.size()) + " accessors)");
  return model.accessors[a];
}

AccessorView view_accessor(const tinygltf::Model& model, int a) {
  const tinygltf::Accessor& acc = accessor_at(model, a);
  const std::string what = "accessor " + std::to_string(a);
  if (acc.sparse.isSparse) throw Error(what + " is sparse, which is not supported");
  if (acc.bufferView < 0) throw Error(what + " has no buffer view");
  if (static_cast<std::size_t>(acc.bufferView) >= model.bufferViews.size())
    throw Error(what + ": buffer view " + std::to_string(acc.bufferView) + " does not exist");
  const tinygltf::BufferView& bv = model.bufferViews[acc.bufferView];
  const std::string bvwhat = "buffer view " + std::to_string(acc.bufferView);
  if (bv.buffer < 0 || static_cast<std::size_t>(bv.buffer) >= model.buffers.size())
    throw Error(bvwhat + ": buffer " + std::to_string(bv.buffer) + " does not exist");
  const tinygltf::Buffer& buf = model.buffers[bv.buffer];
  if (bv.byteOffset > buf.data.size() || bv.byteLength > buf.data.size() - bv.byteOffset)
    throw Error(bvwhat + " reaches past the end of buffer " + std::to_string(bv.buffer));

  const int csize = tinygltf::GetComponentSizeInBytes(static_cast<std::uint32_t>(acc.componentType));
  const int ncomp = tinygltf::GetNumComponentsInType(static_cast<std::uint32_t>(acc.type));
  if (csize <= 0) throw Error(what + " has an unknown component type " + std::to_string(acc.componentType));
  if (ncomp <= 0) throw Error(what + " has an unknown type");
  const std::size_t elem = static_cast<std::size_t>(csize) * static_cast<std::size_t>(ncomp);
  const std::size_t stride = bv.byteStride ? bv.byteStride : elem;
  if (stride < elem)
    throw Error(what + ": byte stride " + idx(stride) + " is smaller than its element size " + idx(elem));
  if (acc.count > 0) {
    const std::size_t len = bv.byteLength;
    if (acc.byteOffset > len || elem > len - acc.byteOffset ||
        (acc.count - 1) > (len - acc.byteOffset - elem) / stride)
      throw Error(what + " reads past the end of " + bvwhat);
  }
  AccessorView v;
  v.data = buf.data.data() + bv.byteOffset + acc.byteOffset;
  v.count = acc.count;
  v.stride = stride;
  v.component_type = acc.componentType;
  v.components = ncomp;
  return v;
}

std::vector<glm::vec3> read_vec3(const tinygltf::Model& model, int a, const char* semantic) {
  const tinygltf::Accessor& acc = accessor_at(model, a);
  const std::string what = "accessor " + std::to_string(a) + " (" + semantic + ")";
  if (acc.componentType != TINYGLTF_COMPONENT_TYPE_FLOAT || acc.type != TINYGLTF_TYPE_VEC3)
    throw Error(what + " must hold float VEC3 elements");
  const AccessorView v = view_accessor(model, a);
  std::vector<glm::vec3> out(v.count);
  for (std::size_t i = 0; i < v.count; ++i) {
    float f[3];
    std::memcpy(f, v.data + i * v.stride, sizeof f);
    if (!std::isfinite(f[0]) || !std::isfinite(f[1]) || !std::isfinite(f[2]))
      throw Error(what + ": element " + idx(i) + " is NaN or infinite");
    out[i] = {f[0], f[1], f[2]};
  }
  return out;
}

// `n` components (at most 4) of each element, as floats: float, or unsigned byte or short
// normalised to [0, 1] (TEXCOORD_n, COLOR_0); the rest of a wider element is dropped.
std::vector<glm::vec4> read_floats(const tinygltf::Model& model, int a, const char* semantic, int n) {
  const tinygltf::Accessor& acc = accessor_at(model, a);
  const std::string what = "accessor " + std::to_string(a) + " (" + semantic + ")";
  const int ct = acc.componentType;
  const bool ok_type = ct == TINYGLTF_COMPONENT_TYPE_FLOAT ||
                       (acc.normalized && (ct == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE ||
                                           ct == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT));
  if (!ok_type) throw Error(what + " must hold float, or normalized unsigned byte or short, components");
  const AccessorView v = view_accessor(model, a);
  if (v.components < n) throw Error(what + " has " + std::to_string(v.components) + " components, needs " +
                                    std::to_string(n));
  std::vector<glm::vec4> out(v.count, glm::vec4(1.0f));
  for (std::size_t i = 0; i < v.count; ++i) {
    const unsigned char* p = v.data + i * v.stride;
    for (int c = 0; c < n; ++c) {
      float f;
      if (ct == TINYGLTF_COMPONENT_TYPE_FLOAT) {
        std::memcpy(&f, p + 4 * c, 4);
      } else if (ct == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE) {
        f = static_cast<float>(p[c]) / 255.0f;
      } else {
        std::uint16_t s;
        std::memcpy(&s, p + 2 * c, 2);
        f = static_cast<float>(s) / 65535.0f;
      }
      if (!std::isfinite(f)) throw Error(what + ": element " + idx(i) + " is NaN or infinite");
      out[i][c] = f;
    }
  }
  return out;
}

std::vector<std::uint32_t> read_indices(const tinygltf::Model& model, int a) {
  const tinygltf::Accessor& acc = accessor_at(model, a);
  const std::string what = "accessor " + std::to_string(a) + " (indices)";
  if (acc.type != TINYGLTF_TYPE_SCALAR) throw Error(what + " must be SCALAR");
  if (acc.componentType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE &&
      acc.componentType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT &&
      acc.componentType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT)
    throw Error(what + " must be unsigned byte, unsigned short or unsigned int");
  const AccessorView v = view_accessor(model, a);
  std::vector<std::uint32_t> out(v.count);
  for (std::size_t i = 0; i < v.count; ++i) {
    const unsigned char* p = v.data + i * v.stride;
    switch (v.component_type) {
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
        out[i] = *p;
        break;
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
        std::uint16_t s;
        std::memcpy(&s, p, 2);
        out[i] = s;
        break;
      }
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
        std::memcpy(&out[i], p, 4);
        break;
      default:
        throw Error(what + " must be unsigned byte, unsigned short or unsigned int");
    }
  }
  return out;
}

const tinygltf::Value* draco_extension(const tinygltf::Primitive& prim) {
  const auto it = prim.extensions.find("KHR_draco_mesh_compression");
  return it == prim.extensions.end() ? nullptr : &it->second;
}

// The primitive's KHR_draco_mesh_compression data: its buffer view's bytes, decoded.
DracoPrimitive decode_draco(const tinygltf::Model& model, const tinygltf::Value& ext, const std::string& what) {
  const std::string ewhat = what + ": KHR_draco_mesh_compression";
  if (!ext.IsObject() || !ext.Has("bufferView") || !ext.Get("bufferView").IsInt() || !ext.Has("attributes") ||
      !ext.Get("attributes").IsObject())
    throw Error(ewhat + " needs a 'bufferView' index and an 'attributes' object");
  const int bvi = ext.Get("bufferView").GetNumberAsInt();
  if (bvi < 0 || static_cast<std::size_t>(bvi) >= model.bufferViews.size())
    throw Error(ewhat + ": buffer view " + std::to_string(bvi) + " does not exist");
  const tinygltf::BufferView& bv = model.bufferViews[bvi];
  if (bv.buffer < 0 || static_cast<std::size_t>(bv.buffer) >= model.buffers.size())
    throw Error(ewhat + ": buffer " + std::to_string(bv.buffer) + " does not exist");
  const tinygltf::Buffer& buf = model.buffers[bv.buffer];
  if (bv.byteOffset > buf.data.size() || bv.byteLength > buf.data.size() - bv.byteOffset)
    throw Error(ewhat + ": buffer view " + std::to_string(bvi) + " reaches past the end of its buffer");
  std::map<std::string, int> ids;
  const tinygltf::Value& attrs = ext.Get("attributes");
  for (const std::string& name : attrs.Keys()) {
    const tinygltf::Value& id = attrs.Get(name);
    if (!id.IsInt() || id.GetNumberAsInt() < 0) throw Error(ewhat + ": attribute " + name + " must be an id");
    ids[name] = id.GetNumberAsInt();
  }
  return decode_draco_mesh({buf.data.data() + bv.byteOffset, bv.byteLength}, ids, ewhat);
}

class Converter {
 public:
  Converter(const tinygltf::Model& model, const ImageBytes& images, const std::string& path)
      : m_(model), images_(images), path_(path) {}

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
          o.name = names.take(node.name.empty() ? "node" + idx(n) : node.name);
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

    // Groups: every named node with children selects the objects of its subtree.
    std::vector<std::size_t> objects_before(order_.size() + 1, 0);  // objects among order_[0, k)
    for (std::size_t k = 0; k < order_.size(); ++k)
      objects_before[k + 1] = objects_before[k] + (object_of[order_[k]] >= 0);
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
      for (std::size_t k = order_pos_[n]; k < order_pos_[n] + subtree_size_[n]; ++k) {
        int id = object_of[order_[k]];
        if (id >= 0) g.objects.push_back(static_cast<ObjectId>(id));
      }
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
      const auto bytes = images_.find(tex.source);
      if (bytes == images_.end()) {
        warn(what + ": " + name + " could not be read; using the factor alone");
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

  const tinygltf::Model& m_;
  const ImageBytes& images_;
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

// Draco-compressed primitives' accessors have no buffer view (their data is in the Draco
// stream), which tinygltf, built without Draco, refuses. Each such accessor is pointed at
// its primitive's Draco buffer view for tinygltf's sake; the loader reads the Draco data
// for those primitives, never the accessors. Returns whether anything changed.
bool point_draco_accessors(json& doc) {
  bool changed = false;
  const auto meshes = doc.find("meshes");
  const auto accessors = doc.find("accessors");
  if (meshes == doc.end() || accessors == doc.end() || !meshes->is_array() || !accessors->is_array()) return false;
  for (json& mesh : *meshes) {
    if (!mesh.is_object() || !mesh.contains("primitives")) continue;
    for (json& prim : mesh["primitives"]) {
      if (!prim.is_object() || !prim.contains("extensions")) continue;
      const json& ext = prim["extensions"];
      if (!ext.is_object() || !ext.contains("KHR_draco_mesh_compression")) continue;
      const json& draco = ext["KHR_draco_mesh_compression"];
      if (!draco.is_object() || !draco.contains("bufferView") || !draco["bufferView"].is_number_unsigned()) continue;
      std::vector<json> refs;
      if (prim.contains("attributes") && prim["attributes"].is_object())
        for (const auto& [name, a] : prim["attributes"].items()) refs.push_back(a);
      if (prim.contains("indices")) refs.push_back(prim["indices"]);
      for (const json& r : refs) {
        if (!r.is_number_unsigned() || r.get<std::size_t>() >= accessors->size()) continue;
        json& acc = (*accessors)[r.get<std::size_t>()];
        if (acc.is_object() && !acc.contains("bufferView")) {
          acc["bufferView"] = draco["bufferView"];
          changed = true;
        }
      }
    }
  }
  return changed;
}

constexpr const char* kMeshopt = "EXT_meshopt_compression";

// EXT_meshopt_compression's fallback buffers may have no data at all (their views are
// decoded from the compressed buffer), which tinygltf refuses; each is given 4 bytes of a
// data URI for its sake. Returns whether anything changed.
bool stand_in_meshopt_fallbacks(json& doc) {
  bool changed = false;
  const auto buffers = doc.find("buffers");
  if (buffers == doc.end() || !buffers->is_array()) return false;
  for (json& b : *buffers) {
    if (!b.is_object() || b.contains("uri") || !b.contains("extensions") || !b["extensions"].is_object()) continue;
    const auto ext = b["extensions"].find(kMeshopt);
    if (ext == b["extensions"].end() || !ext->is_object() || ext->value("fallback", false) != true) continue;
    b["uri"] = "data:application/octet-stream;base64,AAAAAA==";
    b["byteLength"] = 4;
    changed = true;
  }
  return changed;
}

// Each buffer view that EXT_meshopt_compression compresses is decoded into a buffer of its
// own, and pointed at it: the accessors then read it as any other view.
void decode_meshopt_views(tinygltf::Model& model) {
  for (std::size_t i = 0; i < model.bufferViews.size(); ++i) {
    tinygltf::BufferView& bv = model.bufferViews[i];
    const auto it = bv.extensions.find(kMeshopt);
    if (it == bv.extensions.end()) continue;
    const std::string what = "buffer view " + idx(i) + ": " + kMeshopt;
    const tinygltf::Value& e = it->second;
    auto number = [&](const char* key, bool required, std::size_t fallback) -> std::size_t {
      if (!e.IsObject() || !e.Has(key)) {
        if (required) throw Error(what + " lacks '" + key + "'");
        return fallback;
      }
      const tinygltf::Value& v = e.Get(key);
      if (!v.IsNumber() || v.GetNumberAsDouble() < 0.0 || v.GetNumberAsDouble() > 9.0e15 ||
          v.GetNumberAsDouble() != std::floor(v.GetNumberAsDouble()))
        throw Error(what + ": '" + key + "' must be a non-negative integer");
      return static_cast<std::size_t>(v.GetNumberAsDouble());
    };
    auto text = [&](const char* key, const char* fallback) {
      return e.IsObject() && e.Has(key) && e.Get(key).IsString() ? e.Get(key).Get<std::string>() : std::string(fallback);
    };
    const std::size_t buffer = number("buffer", true, 0), offset = number("byteOffset", false, 0),
                      length = number("byteLength", true, 0);
    MeshoptView view{.count = number("count", true, 0), .stride = number("byteStride", true, 0)};
    const std::string mode = text("mode", ""), filter = text("filter", "NONE");
    if (mode == "ATTRIBUTES") view.mode = MeshoptView::Mode::Attributes;
    else if (mode == "TRIANGLES") view.mode = MeshoptView::Mode::Triangles;
    else if (mode == "INDICES") view.mode = MeshoptView::Mode::Indices;
    else throw Error(what + ": mode '" + mode + "' (ATTRIBUTES, TRIANGLES or INDICES)");
    if (filter == "NONE") view.filter = MeshoptView::Filter::None;
    else if (filter == "OCTAHEDRAL") view.filter = MeshoptView::Filter::Octahedral;
    else if (filter == "QUATERNION") view.filter = MeshoptView::Filter::Quaternion;
    else if (filter == "EXPONENTIAL") view.filter = MeshoptView::Filter::Exponential;
    else throw Error(what + ": filter '" + filter + "' (NONE, OCTAHEDRAL, QUATERNION or EXPONENTIAL)");
    if (buffer >= model.buffers.size())
      throw Error(what + ": buffer " + std::to_string(buffer) + " does not exist");
    const std::vector<unsigned char>& data = model.buffers[buffer].data;
    if (offset > data.size() || length > data.size() - offset)
      throw Error(what + " reaches past the end of buffer " + std::to_string(buffer));
    tinygltf::Buffer decoded;
    decoded.data = decode_meshopt({data.data() + offset, length}, view, what);
    if (decoded.data.size() < bv.byteLength)
      throw Error(what + ": decodes to " + idx(decoded.data.size()) + " bytes, less than the view's " +
                  idx(bv.byteLength));
    model.buffers.push_back(std::move(decoded));
    bv.buffer = static_cast<int>(model.buffers.size()) - 1;
    bv.byteOffset = 0;
  }
}

// A GLB with another JSON chunk, its binary chunk as it was.
std::vector<unsigned char> with_json(const std::vector<unsigned char>& glb, std::string json_text) {
  while (json_text.size() % 4) json_text.push_back(' ');
  const std::uint32_t old_json = read_u32(glb.data() + 12);
  const std::size_t rest = 20 + static_cast<std::size_t>(old_json);  // the chunks after the JSON one
  std::vector<unsigned char> out(12);
  std::memcpy(out.data(), glb.data(), 12);
  auto put_u32 = [&](std::uint32_t v) {
    unsigned char b[4];
    std::memcpy(b, &v, 4);
    out.insert(out.end(), b, b + 4);
  };
  put_u32(static_cast<std::uint32_t>(json_text.size()));
  put_u32(0x4E4F534Au);
  out.insert(out.end(), json_text.begin(), json_text.end());
  if (rest < glb.size()) out.insert(out.end(), glb.begin() + static_cast<long>(rest), glb.end());
  const std::uint32_t length = static_cast<std::uint32_t>(out.size());
  std::memcpy(out.data() + 8, &length, 4);
  return out;
}

SceneDesc load(const std::string& path) {
  std::vector<unsigned char> bytes = read_file(path);
  if (bytes.empty()) throw Error("file is empty");
  if (bytes.size() > std::numeric_limits<unsigned int>::max()) throw Error("file is too large");
  const bool binary = is_glb(bytes);
  std::string text = binary ? glb_json(bytes) : std::string(bytes.begin(), bytes.end());

  check_json_depth(text);
  json doc;
  try {
    doc = json::parse(text);
  } catch (const json::exception& e) {
    throw Error(std::string("invalid JSON: ") + e.what());
  }
  JsonChecker(doc).run();
  if (const auto it = doc.find("extensionsRequired"); it != doc.end()) {
    for (const json& e : *it) {
      const std::string name = e.get<std::string>();
      if (std::find(std::begin(kSupportedRequired), std::end(kSupportedRequired), name) ==
          std::end(kSupportedRequired))
        throw Error("requires unsupported extension '" + name + "'");
    }
  }
  const bool pointed = point_draco_accessors(doc);
  if (stand_in_meshopt_fallbacks(doc) || pointed) {
    text = doc.dump();
    if (binary) bytes = with_json(bytes, text);
  }

  tinygltf::TinyGLTF loader;
  ImageBytes images;
  loader.SetImageLoader(keep_image, &images);
  tinygltf::Model model;
  std::string err, warn;  // warnings are not fatal
  std::string base_dir = std::filesystem::path(path).parent_path().string();
  if (base_dir.empty()) base_dir = ".";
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
    throw Error(msg.empty() ? "cannot be parsed as glTF" : msg);
  }

  decode_meshopt_views(model);
  SceneDesc scene = Converter(model, images, path).run();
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
