// glTF's first stage: the file read whole, its GLB container opened, and its JSON checked
// against the structure splitray reads (tinygltf skips members of the wrong type without a
// word), then rewritten where tinygltf would refuse what splitray decodes itself.
#include "core/gltf_parts.h"

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/gltf_meshopt.h"

namespace splitray::gltf {

namespace {

using nlohmann::json;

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

// EXT_meshopt_compression's fallback buffers may have no data at all (their views are
// decoded from the compressed buffer), which tinygltf refuses; each is given 4 bytes of a
// data URI for its sake. Returns whether anything changed.
bool stand_in_meshopt_fallbacks(json& doc) {
  bool changed = false;
  const auto buffers = doc.find("buffers");
  if (buffers == doc.end() || !buffers->is_array()) return false;
  for (json& b : *buffers) {
    if (!b.is_object() || b.contains("uri") || !b.contains("extensions") || !b["extensions"].is_object()) continue;
    const auto ext = b["extensions"].find(kMeshoptExtension);
    if (ext == b["extensions"].end() || !ext->is_object() || ext->value("fallback", false) != true) continue;
    b["uri"] = "data:application/octet-stream;base64,AAAAAA==";
    b["byteLength"] = 4;
    changed = true;
  }
  return changed;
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

}  // namespace

GltfDocument read_document(const std::string& path) {
  GltfDocument d;
  std::vector<unsigned char>& bytes = d.bytes;
  bytes = read_file(path);
  if (bytes.empty()) throw Error("file is empty");
  if (bytes.size() > std::numeric_limits<unsigned int>::max()) throw Error("file is too large");
  const bool binary = d.binary = is_glb(bytes);
  std::string& text = d.text;
  text = binary ? glb_json(bytes) : std::string(bytes.begin(), bytes.end());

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

  return d;
}

}  // namespace splitray::gltf
