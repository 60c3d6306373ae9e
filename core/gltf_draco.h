// KHR_draco_mesh_compression: a glTF primitive's Draco-compressed vertices and triangles,
// decoded with Google's Draco library. Kept out of the glTF loader's translation unit so
// that Draco's headers and tinygltf's do not meet.
#pragma once

#include <cstdint>
#include <map>
#include <span>
#include <string>
#include <vector>

#include <glm/glm.hpp>

namespace splitray {

// Per vertex: positions always, the rest where the data has them (else empty).
struct DracoPrimitive {
  std::vector<glm::vec3> positions, normals, colors;
  std::vector<glm::vec2> uv0, uv1;
  std::vector<std::uint32_t> indices;  // three per triangle
};

// `attributes`: the glTF attribute names (POSITION, NORMAL, TEXCOORD_0, TEXCOORD_1,
// COLOR_0) with their Draco unique ids; others are ignored. Throws splitray::Error, in one
// line starting with `what`, on data that does not decode or lacks what it names.
DracoPrimitive decode_draco_mesh(std::span<const std::uint8_t> bytes, const std::map<std::string, int>& attributes,
                                 const std::string& what);

}  // namespace splitray
