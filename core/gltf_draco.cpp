#include "core/gltf_draco.h"

#include <cmath>
#include <limits>

#include <draco/compression/decode.h>

#include "core/error.h"

namespace splitray {

namespace {

// The most vertices and triangles a decoded primitive may have (as the loader's limits).
constexpr std::size_t kMaxElements = std::size_t{1} << 28;

}  // namespace

DracoPrimitive decode_draco_mesh(std::span<const std::uint8_t> bytes, const std::map<std::string, int>& attributes,
                                 const std::string& what) {
  draco::DecoderBuffer in;
  in.Init(reinterpret_cast<const char*>(bytes.data()), bytes.size());
  draco::Decoder decoder;
  auto decoded = decoder.DecodeMeshFromBuffer(&in);
  if (!decoded.ok()) throw Error(what + ": cannot decode: " + decoded.status().error_msg_string());
  const draco::Mesh& mesh = *decoded.value();
  const std::size_t points = mesh.num_points();
  if (points > kMaxElements || mesh.num_faces() > kMaxElements)
    throw Error(what + ": too many vertices or triangles");

  auto attribute = [&](const char* name, int components) -> const draco::PointAttribute* {
    const auto it = attributes.find(name);
    if (it == attributes.end()) return nullptr;
    const draco::PointAttribute* a = mesh.GetAttributeByUniqueId(static_cast<std::uint32_t>(it->second));
    if (!a) throw Error(what + ": no Draco attribute with id " + std::to_string(it->second) + " for " + name);
    if (a->num_components() < components)
      throw Error(what + ": attribute " + name + " has " + std::to_string(a->num_components()) + " components");
    return a;
  };
  auto read = [&](const char* name, int n, auto& out) {
    const draco::PointAttribute* a = attribute(name, n);
    if (!a) return;
    out.resize(points);
    for (std::size_t i = 0; i < points; ++i) {
      float v[4] = {0, 0, 0, 1};
      if (!a->ConvertValue<float>(a->mapped_index(draco::PointIndex(static_cast<std::uint32_t>(i))),
                                  static_cast<std::int8_t>(n), v))
        throw Error(what + ": attribute " + name + " cannot be read as floats");
      for (int c = 0; c < n; ++c) {
        if (!std::isfinite(v[c])) throw Error(what + ": attribute " + name + " is NaN or infinite");
        out[i][c] = v[c];
      }
    }
  };
  DracoPrimitive p;
  if (!attributes.count("POSITION")) throw Error(what + " has no POSITION attribute");
  read("POSITION", 3, p.positions);
  read("NORMAL", 3, p.normals);
  read("TEXCOORD_0", 2, p.uv0);
  read("TEXCOORD_1", 2, p.uv1);
  read("COLOR_0", 3, p.colors);
  p.indices.reserve(3 * static_cast<std::size_t>(mesh.num_faces()));
  for (draco::FaceIndex f(0); f < mesh.num_faces(); ++f)
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t i = mesh.face(f)[k].value();
      if (i >= points) throw Error(what + ": a triangle's vertex " + std::to_string(i) + " out of range");
      p.indices.push_back(i);
    }
  return p;
}

}  // namespace splitray
