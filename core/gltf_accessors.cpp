// glTF's accessors read with every index, offset, stride and count checked, and the
// compressed forms (KHR_draco_mesh_compression, EXT_meshopt_compression) decoded.
#include "core/gltf_parts.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/gltf_meshopt.h"

namespace splitray::gltf {

namespace {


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

}  // namespace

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

// Each buffer view that EXT_meshopt_compression compresses is decoded into a buffer of its
// own, and pointed at it: the accessors then read it as any other view.
void decode_meshopt_views(tinygltf::Model& model) {
  for (std::size_t i = 0; i < model.bufferViews.size(); ++i) {
    tinygltf::BufferView& bv = model.bufferViews[i];
    const auto it = bv.extensions.find(kMeshoptExtension);
    if (it == bv.extensions.end()) continue;
    const std::string what = "buffer view " + idx(i) + ": " + kMeshoptExtension;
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

}  // namespace splitray::gltf
