// The glTF loader's parts (core/gltf_*.cpp), each a stage of reading a file: the JSON and
// its container (gltf_json.cpp), the accessors and compressed meshes (gltf_accessors.cpp),
// the materials (gltf_materials.cpp); gltf_loader.cpp converts the nodes and calls them.
// Internal to the loader: nothing outside core/gltf_*.cpp includes this.
#pragma once

#include <tiny_gltf.h>

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <glm/glm.hpp>

#include "core/gltf_draco.h"
#include "core/scene_desc.h"

namespace splitray::gltf {

inline std::string idx(std::size_t i) { return std::to_string(i); }

// The file's bytes, and its JSON checked and, where tinygltf needs it, rewritten (a GLB's
// bytes then carry the new JSON chunk).
struct GltfDocument {
  std::vector<unsigned char> bytes;
  std::string text;
  bool binary = false;
};
GltfDocument read_document(const std::string& path);

// A checked view of an accessor's elements.
struct AccessorView {
  const unsigned char* data = nullptr;
  std::size_t count = 0;
  std::size_t stride = 0;
  int component_type = 0;
  int components = 0;
};
std::vector<glm::vec3> read_vec3(const tinygltf::Model& model, int a, const char* semantic);
// n floats an element (VEC2, VEC3 or VEC4 of float or normalized unsigned byte or short).
std::vector<glm::vec4> read_floats(const tinygltf::Model& model, int a, const char* semantic, int n);
std::vector<std::uint32_t> read_indices(const tinygltf::Model& model, int a);
const tinygltf::Value* draco_extension(const tinygltf::Primitive& prim);
DracoPrimitive decode_draco(const tinygltf::Model& model, const tinygltf::Value& ext, const std::string& what);
void decode_meshopt_views(tinygltf::Model& model);

glm::vec3 to_float(const glm::dvec3& v, const std::string& what);
glm::vec3 extras_vec3(const tinygltf::Value& v, const std::string& what);
float extras_number(const tinygltf::Value& v, const std::string& what);
// extras.splitray of some glTF object, or nullptr.
const tinygltf::Value* splitray_extras(const tinygltf::Value& extras, const std::string& what);
double ext_number(const tinygltf::ExtensionMap& ext, const char* name, const char* key, double fallback);
Material convert_material(const tinygltf::Material& gm, std::size_t index);

}  // namespace splitray::gltf
