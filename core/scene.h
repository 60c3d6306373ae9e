// The scene ready to trace: a SceneDesc plus its Embree structures. Every object is its
// own Embree geometry (a bottom-level scene, built once) inside one Embree instance, so
// moving an object is a transform update plus a top-level commit, never a rebuild.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include <glm/glm.hpp>

#include "core/scene_desc.h"

// Opaque Embree handles, so that users of this header need no Embree include.
typedef struct RTCDeviceTy* RTCDevice;
typedef struct RTCSceneTy* RTCScene;
struct RTCFilterFunctionNArguments;

namespace splitray {

// A top-level Embree scene over some of the scene's objects. The instance of object i has
// geometry id i, so a hit's instance id is the object id whatever the subset.
class InstanceSet {
 public:
  InstanceSet(const InstanceSet&) = delete;
  InstanceSet& operator=(const InstanceSet&) = delete;
  ~InstanceSet();

  RTCScene handle() const { return scene_; }
  const std::vector<ObjectId>& members() const { return members_; }
  bool contains(ObjectId id) const { return id < in_set_.size() && in_set_[id]; }

 private:
  friend class Scene;
  InstanceSet() = default;
  RTCScene scene_ = nullptr;
  std::vector<ObjectId> members_;
  std::vector<bool> in_set_;
};

// Per-object data the shading needs in world space.
struct ObjectXform {
  glm::mat4 to_world{1.0f};
  glm::mat3 normal_to_world{1.0f};  // inverse transpose of the upper 3x3
};

class Scene {
 public:
  // Validates `desc` (throws splitray::Error) and builds the Embree structures.
  explicit Scene(SceneDesc desc);
  Scene(const Scene&) = delete;
  Scene& operator=(const Scene&) = delete;
  ~Scene();

  const SceneDesc& desc() const { return desc_; }
  std::size_t object_count() const { return desc_.objects.size(); }
  const ObjectDesc& object(ObjectId id) const { return desc_.objects[id]; }
  const ObjectXform& xform(ObjectId id) const { return xforms_[id]; }
  const Material& material(MaterialId id) const { return desc_.materials[id]; }
  const std::vector<Light>& lights() const { return desc_.lights; }
  // Bit l set: light l casts shadow rays (Light::shadows); the others reach every point.
  std::uint32_t shadowed_lights() const { return shadowed_; }
  // The unit direction towards directional light l, -normalize(direction), computed once
  // (a light's direction does not change; headlights move their position only).
  const glm::vec3& toward_light(int l) const { return toward_[static_cast<std::size_t>(l)]; }
  // Whether material m reads any texture (else a hit's texture footprint goes unused).
  bool textured(MaterialId m) const { return textured_[m]; }
  // Moves the headlights (Light::follows_eye) to the eye of the view about to be rendered.
  void set_eye(const glm::vec3& eye);
  const Camera& camera() const { return desc_.camera; }
  void set_camera(const Camera& c) { desc_.camera = c; }

  // Moves an object: updates its instance in every instance set and recommits them.
  void set_transform(ObjectId id, const glm::mat4& to_world);
  const glm::mat4& transform(ObjectId id) const { return desc_.objects[id].transform; }
  Bounds world_bounds(ObjectId id) const;

  // The instance set of the whole scene.
  const InstanceSet& all() const { return *sets_.front(); }
  // The instance set of one object alone: a ray's hit on an object is the same, bit for
  // bit, whether the set holds only that object or others too.
  const InstanceSet& solo(ObjectId id) const { return *solo_[id]; }
  // A new instance set over `ids` (kept up to date by set_transform until released).
  const InstanceSet& make_set(std::span<const ObjectId> ids);
  void release_set(const InstanceSet& set);

  // Whether triangle `prim` of object `id` is cut out at barycentrics (u, v): its material
  // is alpha-masked and its alpha there is below the cutoff.
  bool masked_out(ObjectId id, std::uint32_t prim, float u, float v) const;

  // A length that scales ray offsets to the scene's size.
  float epsilon() const { return epsilon_; }

 private:
  void update_instance(RTCScene top, ObjectId id);
  static void alpha_filter(const RTCFilterFunctionNArguments* args);

  SceneDesc desc_;
  RTCDevice device_ = nullptr;
  std::vector<RTCScene> blas_;  // one bottom-level scene per object
  std::vector<ObjectXform> xforms_;
  std::vector<std::unique_ptr<InstanceSet>> sets_;
  std::vector<const InstanceSet*> solo_;
  float epsilon_ = 1e-4f;
  // What each object's Embree filter reads to cut out its alpha-masked triangles.
  struct AlphaTest {
    const Scene* scene;
    ObjectId object;
  };
  std::vector<AlphaTest> alpha_tests_;
  std::uint32_t shadowed_ = 0;
  std::vector<glm::vec3> toward_;
  std::vector<bool> textured_;
};

}  // namespace splitray
