#include "core/scene.h"

#include <algorithm>
#include <cstring>

#include <embree3/rtcore.h>

#include "core/error.h"

namespace splitray {

namespace {

void device_error(void*, RTCError code, const char* message) {
  // Embree reports through this callback; the call that failed is checked by its caller.
  (void)code;
  (void)message;
}

void check(RTCDevice device, const char* what) {
  RTCError e = rtcGetDeviceError(device);
  if (e != RTC_ERROR_NONE) throw Error(std::string("Embree failed to ") + what + " (error " + std::to_string(e) + ")");
}

ObjectXform make_xform(const glm::mat4& m) {
  return {m, glm::transpose(glm::inverse(glm::mat3(m)))};
}

}  // namespace

InstanceSet::~InstanceSet() {
  if (scene_) rtcReleaseScene(scene_);
}

bool Scene::masked_out(ObjectId id, std::uint32_t prim, float u, float v) const {
  const Mesh& mesh = desc_.objects[id].mesh;
  const Material& m = desc_.materials[mesh.materials[prim]];
  if (m.alpha_mode != AlphaMode::Mask) return false;
  const std::uint32_t i0 = mesh.indices[3 * prim], i1 = mesh.indices[3 * prim + 1], i2 = mesh.indices[3 * prim + 2];
  // The finest level: a filter knows no ray cone, and every query must answer alike.
  auto read = [&](const TextureRef& ref) {
    const std::vector<glm::vec2>& uvs = ref.texcoord == 0 ? mesh.uv0 : mesh.uv1;
    if (!ref.present() || uvs.empty()) return glm::vec4(1.0f);
    const glm::vec2 uv = (1.0f - u - v) * uvs[i0] + u * uvs[i1] + v * uvs[i2];
    return sample_texture(*desc_.textures[static_cast<std::size_t>(ref.image)], ref, transform_uv(ref, uv), 0.0f);
  };
  return m.alpha * read(m.base_color_texture).a * read(m.alpha_texture).r < m.alpha_cutoff;
}

void Scene::alpha_filter(const RTCFilterFunctionNArguments* args) {
  const auto* test = static_cast<const AlphaTest*>(args->geometryUserPtr);
  for (unsigned i = 0; i < args->N; ++i) {
    if (args->valid[i] != -1) continue;
    const float u = RTCHitN_u(args->hit, args->N, i), v = RTCHitN_v(args->hit, args->N, i);
    const unsigned prim = RTCHitN_primID(args->hit, args->N, i);
    if (test->scene->masked_out(test->object, prim, u, v)) args->valid[i] = 0;
  }
}

Scene::Scene(SceneDesc desc) : desc_(std::move(desc)) {
  desc_.validate();
  device_ = rtcNewDevice(nullptr);
  if (!device_) throw Error("cannot create the Embree device");
  rtcSetDeviceErrorFunction(device_, device_error, nullptr);

  const std::size_t n = desc_.objects.size();
  blas_.resize(n, nullptr);
  alpha_tests_.reserve(n);  // the filters keep pointers into it
  xforms_.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Mesh& mesh = desc_.objects[i].mesh;
    RTCScene blas = rtcNewScene(device_);
    blas_[i] = blas;
    if (mesh.triangle_count() > 0) {
      RTCGeometry geom = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_TRIANGLE);
      auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                            3 * sizeof(float), mesh.positions.size()));
      auto* idx = static_cast<unsigned*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                                 3 * sizeof(unsigned), mesh.triangle_count()));
      if (!v || !idx) {
        rtcReleaseGeometry(geom);
        check(device_, "allocate a mesh");
        throw Error("Embree failed to allocate a mesh");
      }
      std::memcpy(v, mesh.positions.data(), mesh.positions.size() * sizeof(glm::vec3));
      std::memcpy(idx, mesh.indices.data(), mesh.indices.size() * sizeof(unsigned));
      if (std::any_of(mesh.materials.begin(), mesh.materials.end(),
                      [&](MaterialId m) { return desc_.materials[m].alpha_mode == AlphaMode::Mask; })) {
        // Cut-outs: the same filter answers every query, so every path sees the same hits.
        alpha_tests_.push_back({this, static_cast<ObjectId>(i)});
        rtcSetGeometryUserData(geom, &alpha_tests_.back());
        rtcSetGeometryIntersectFilterFunction(geom, alpha_filter);
        rtcSetGeometryOccludedFilterFunction(geom, alpha_filter);
      }
      rtcCommitGeometry(geom);
      rtcAttachGeometryByID(blas, geom, 0);
      rtcReleaseGeometry(geom);
    }
    rtcCommitScene(blas);
    check(device_, "build an object");
    xforms_[i] = make_xform(desc_.objects[i].transform);
  }

  Bounds b = desc_.bounds();
  float size = b.empty() ? 1.0f : glm::length(b.extent());
  epsilon_ = 1e-5f * std::max(1.0f, size);
  for (std::size_t l = 0; l < desc_.lights.size(); ++l) {
    if (desc_.lights[l].shadows) shadowed_ |= std::uint32_t{1} << l;
    toward_.push_back(-glm::normalize(desc_.lights[l].direction));
  }
  for (const Material& m : desc_.materials) {
    const auto refs = m.textures();
    textured_.push_back(std::any_of(refs.begin(), refs.end(), [](const TextureRef* t) { return t->present(); }));
  }

  std::vector<ObjectId> everything(n);
  for (std::size_t i = 0; i < n; ++i) everything[i] = static_cast<ObjectId>(i);
  make_set(everything);
  for (ObjectId id = 0; id < n; ++id) solo_.push_back(&make_set(std::span<const ObjectId>(&id, 1)));
}

Scene::~Scene() {
  sets_.clear();
  for (RTCScene s : blas_)
    if (s) rtcReleaseScene(s);
  if (device_) rtcReleaseDevice(device_);
}

void Scene::update_instance(RTCScene top, ObjectId id) {
  RTCGeometry inst = rtcGetGeometry(top, id);
  rtcSetGeometryTransform(inst, 0, RTC_FORMAT_FLOAT4X4_COLUMN_MAJOR, &desc_.objects[id].transform[0][0]);
  rtcCommitGeometry(inst);
}

const InstanceSet& Scene::make_set(std::span<const ObjectId> ids) {
  auto set = std::unique_ptr<InstanceSet>(new InstanceSet());
  set->scene_ = rtcNewScene(device_);
  set->in_set_.assign(desc_.objects.size(), false);
  for (ObjectId id : ids) {
    if (id >= desc_.objects.size()) throw Error("object id " + std::to_string(id) + " out of range");
    if (set->in_set_[id]) continue;
    set->in_set_[id] = true;
    set->members_.push_back(id);
    RTCGeometry inst = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_INSTANCE);
    rtcSetGeometryInstancedScene(inst, blas_[id]);
    rtcSetGeometryTransform(inst, 0, RTC_FORMAT_FLOAT4X4_COLUMN_MAJOR, &desc_.objects[id].transform[0][0]);
    rtcCommitGeometry(inst);
    rtcAttachGeometryByID(set->scene_, inst, id);
    rtcReleaseGeometry(inst);
  }
  rtcCommitScene(set->scene_);
  check(device_, "build an instance set");
  sets_.push_back(std::move(set));
  return *sets_.back();
}

void Scene::release_set(const InstanceSet& set) {
  if (&set == sets_.front().get() || std::find(solo_.begin(), solo_.end(), &set) != solo_.end())
    throw Error("the scene's own instance sets cannot be released");
  std::erase_if(sets_, [&](const auto& p) { return p.get() == &set; });
}

void Scene::set_eye(const glm::vec3& eye) {
  for (Light& l : desc_.lights)
    if (l.follows_eye) l.position = eye;
}

void Scene::set_transform(ObjectId id, const glm::mat4& to_world) {
  if (id >= desc_.objects.size()) throw Error("object id " + std::to_string(id) + " out of range");
  desc_.objects[id].transform = to_world;
  xforms_[id] = make_xform(to_world);
  for (auto& set : sets_) {
    if (!set->contains(id)) continue;
    update_instance(set->scene_, id);
    rtcCommitScene(set->scene_);
  }
}

Bounds Scene::world_bounds(ObjectId id) const { return desc_.objects[id].world_bounds(); }

}  // namespace splitray
