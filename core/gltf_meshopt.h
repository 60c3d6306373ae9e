// EXT_meshopt_compression: a glTF buffer view's bytes, compressed by meshoptimizer's
// vertex or index codec (and filter), decoded at load with Debian's libmeshoptimizer.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace splitray {

inline constexpr const char* kMeshoptExtension = "EXT_meshopt_compression";

// The extension's fields, as the buffer view carries them.
struct MeshoptView {
  enum class Mode { Attributes, Triangles, Indices };
  enum class Filter { None, Octahedral, Quaternion, Exponential };
  Mode mode = Mode::Attributes;
  Filter filter = Filter::None;
  std::size_t count = 0;   // elements (vertices or indices)
  std::size_t stride = 0;  // bytes an element
};

// The most bytes one buffer view may decode to: a file cannot ask for more memory than this
// before its data has been seen to hold it.
inline constexpr std::size_t kMaxMeshoptBytes = std::size_t{1} << 31;

// Decodes `compressed` into count * stride bytes. Throws splitray::Error, in one line
// starting with `what`, where the fields are not ones the codec has or the data does not
// decode.
std::vector<std::uint8_t> decode_meshopt(std::span<const std::uint8_t> compressed, const MeshoptView& view,
                                         const std::string& what);

}  // namespace splitray
