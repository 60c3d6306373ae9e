// glTF materials onto the Whitted rule (docs/scene_formats.md, "Materials"), and the
// splitray extras that give exact parameters.
#include "core/gltf_parts.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "core/error.h"
#include "core/pbr.h"

namespace splitray::gltf {

glm::vec3 to_float(const glm::dvec3& v, const std::string& what) {
  glm::vec3 f(v);
  if (!std::isfinite(f.x) || !std::isfinite(f.y) || !std::isfinite(f.z))
    throw Error(what + " is NaN or infinite");
  return f;
}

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

}  // namespace splitray::gltf
