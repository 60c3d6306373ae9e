#include "core/gltf_meshopt.h"

#include <meshoptimizer.h>

#include "core/error.h"

namespace splitray {

std::vector<std::uint8_t> decode_meshopt(std::span<const std::uint8_t> compressed, const MeshoptView& v,
                                         const std::string& what) {
  using Mode = MeshoptView::Mode;
  using Filter = MeshoptView::Filter;
  const std::string s = std::to_string(v.stride);
  switch (v.mode) {
    case Mode::Attributes:
      if (v.stride == 0 || v.stride % 4 != 0 || v.stride > 256)
        throw Error(what + ": byteStride " + s + " (ATTRIBUTES takes a multiple of 4, at most 256)");
      break;
    case Mode::Triangles:
    case Mode::Indices:
      if (v.stride != 2 && v.stride != 4) throw Error(what + ": byteStride " + s + " (indices take 2 or 4)");
      if (v.mode == Mode::Triangles && v.count % 3 != 0)
        throw Error(what + ": TRIANGLES of " + std::to_string(v.count) + " indices (not a multiple of 3)");
      if (v.filter != Filter::None) throw Error(what + ": a filter on indices");
      break;
  }
  if (v.count > kMaxMeshoptBytes / v.stride)
    throw Error(what + ": decodes to more than " + std::to_string(kMaxMeshoptBytes) + " bytes");
  switch (v.filter) {
    case Filter::None: break;
    case Filter::Octahedral:
      if (v.stride != 4 && v.stride != 8) throw Error(what + ": OCTAHEDRAL with byteStride " + s + " (4 or 8)");
      break;
    case Filter::Quaternion:
      if (v.stride != 8) throw Error(what + ": QUATERNION with byteStride " + s + " (8)");
      break;
    case Filter::Exponential:
      break;  // any multiple of 4, as ATTRIBUTES is
  }

  std::vector<std::uint8_t> out(v.count * v.stride);
  int rc = 0;
  switch (v.mode) {
    case Mode::Attributes:
      rc = meshopt_decodeVertexBuffer(out.data(), v.count, v.stride, compressed.data(), compressed.size());
      break;
    case Mode::Triangles:
      rc = meshopt_decodeIndexBuffer(out.data(), v.count, v.stride, compressed.data(), compressed.size());
      break;
    case Mode::Indices:
      rc = meshopt_decodeIndexSequence(out.data(), v.count, v.stride, compressed.data(), compressed.size());
      break;
  }
  if (rc != 0) throw Error(what + ": the compressed data does not decode (meshoptimizer error " + std::to_string(rc) + ")");
  switch (v.filter) {
    case Filter::None: break;
    case Filter::Octahedral: meshopt_decodeFilterOct(out.data(), v.count, v.stride); break;
    case Filter::Quaternion: meshopt_decodeFilterQuat(out.data(), v.count, v.stride); break;
    case Filter::Exponential: meshopt_decodeFilterExp(out.data(), v.count, v.stride); break;
  }
  return out;
}

}  // namespace splitray
