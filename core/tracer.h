// The reference: a full Whitted ray trace of an instance set (normally the whole scene).
// Everything splitray computes another way is checked against this.
#pragma once

#include <atomic>
#include <cstdint>
#include <span>
#include <vector>

#include "core/camera.h"
#include "core/image.h"
#include "core/scene.h"
#include "core/shading.h"
#include "core/tiling.h"

namespace splitray {

// Rays traced, by kind.
struct RayCounts {
  std::uint64_t primary = 0;
  std::uint64_t reflected = 0;
  std::uint64_t refracted = 0;
  std::uint64_t shadow = 0;

  std::uint64_t total() const { return primary + reflected + refracted + shadow; }
  RayCounts& operator+=(const RayCounts& o) {
    primary += o.primary;
    reflected += o.reflected;
    refracted += o.refracted;
    shadow += o.shadow;
    return *this;
  }
};


// Every ray a trace asked Embree about, for benchmarks that replay them bare. Logging
// is for single-threaded renders only.
struct RayLog {
  std::vector<Ray> intersect;  // primary, reflected and refracted rays
  std::vector<Ray> occluded;   // shadow rays
};

class Tracer {
 public:
  Tracer(const Scene& scene, const InstanceSet& set, int depth);
  explicit Tracer(const Scene& scene, int depth = 1) : Tracer(scene, scene.all(), depth) {}

  // Radiance along a ray that starts at tree level `level` (0 = primary).
  glm::vec3 trace(const Ray& ray, int level, RayCounts& counts) const;
  // The same, for a ray whose closest hit (or miss) is already known.
  glm::vec3 shade(const Ray& ray, const std::optional<Hit>& hit, int level, RayCounts& counts) const;

  // The traversal itself, telling `visit` about every node of the ray tree in depth-first
  // order (a node, then its reflected subtree, then its refracted subtree): node 0 is the
  // ray given, node k's reflected child is 2k+1 and its refracted child 2k+2.
  //   visit.miss(node, ray)                                        the ray left the scene
  //   visit.hit(node, ray, hit, surface, local, visible, children) it hit; `visible`:
  //     unblocked lights; `children`: the rays it spawns (Tracer::children)
  template <class Visit>
  glm::vec3 shade_node(const Ray& ray, const std::optional<Hit>& hit, int level, int node, RayCounts& counts,
                       Visit& visit) const;
  // The rest of shade_node() for a hit already shaded whose shadow rays are answered
  // (`visible`): its children, then the sum.
  template <class Visit>
  glm::vec3 shade_lit_node(const Ray& ray, const Hit& hit, const SurfaceHit& sh, const LocalShading& s,
                           LightMask visible, int level, int node, RayCounts& counts, Visit& visit) const;
  const InstanceSet& set() const { return set_; }
  // Which child rays a hit at tree level `level` spawns (kReflectedChild, kRefractedChild):
  // those with weight, above the depth limit.
  std::uint8_t children(const LocalShading& s, int level) const {
    if (level >= depth_) return 0;
    return static_cast<std::uint8_t>((has_weight(s.reflect_weight) ? kReflectedChild : 0) |
                                     (has_weight(s.refract_weight) ? kRefractedChild : 0));
  }
  // Lights (of those set in `lit`) whose shadow rays from `hit` are not blocked.
  LightMask visible_lights(const SurfaceHit& hit, LightMask lit, RayCounts& counts) const;

  // The whole image, tiles in parallel; the same pixels whatever the thread count. Each
  // pixel's ray goes through its sub-pixel sample `sample` (sample_offset(): 0 is the centre).
  // Sample 0's primary rays are asked alone, as the split path asks them; the others', which
  // no split frame is compared with, in packets of 4x2 (query.h).
  Image render(const Camera& camera, int width, int height, RayCounts* counts = nullptr,
               std::uint32_t sample = 0) const;
  // The same into an image of the size wanted: a frame buffer reused from frame to frame
  // costs no fresh memory (new pages cost more here than a tenth of the trace).
  // `cancel`, when it becomes true (set by another thread), stops the trace at the next
  // tile: false is then returned, and the image is only partly traced.
  bool render(const Camera& camera, Image& image, RayCounts* counts = nullptr, std::uint32_t sample = 0,
              const std::atomic<bool>* cancel = nullptr) const;
  // Sample 0's image for a frame that no exact frame is compared with (a reduced-resolution
  // trace while the camera moves): its primary rays in packets, at the cost of a choice at
  // a crack or a tie that the split path may make otherwise (query.h).
  void render_approximate(const Camera& camera, Image& image, RayCounts* counts = nullptr) const;
  // The same for some of the image's tiles only (tiling.h's indices), the other pixels
  // left as they are: tile by tile, the bits that render() gives them.
  void render_tiles(const Camera& camera, Image& image, std::span<const std::uint32_t> tiles,
                    RayCounts* counts = nullptr, std::uint32_t sample = 0) const;
  // `spp` samples a pixel (samples 0 .. spp-1), box-filtered: the mean of `spp` renders.
  Image render_spp(const Camera& camera, int width, int height, int spp, RayCounts* counts = nullptr) const;

  int depth() const { return depth_; }
  void set_ray_log(RayLog* log) { log_ = log; }

 private:
  // The primary rays of `rect`'s pixels through sub-pixel sample `sample`, each pixel
  // shaded into `image`: asked alone or in packets (intersect_packet).
  void trace_pixels(const CameraRays& rays, std::uint32_t sample, bool packets, const TileRect& rect, Image& image,
                    RayCounts& counts) const;
  bool render(const Camera& camera, Image& image, RayCounts* counts, std::uint32_t sample, bool packets,
              const std::atomic<bool>* cancel) const;

  const Scene& scene_;
  const InstanceSet& set_;
  int depth_;
  RayLog* log_ = nullptr;
};

// A visitor that looks at nothing.
struct NoVisit {
  void miss(int, const Ray&) {}
  void hit(int, const Ray&, const Hit&, const SurfaceHit&, const LocalShading&, LightMask, std::uint8_t) {}
};

template <class Visit>
glm::vec3 Tracer::shade_node(const Ray& ray, const std::optional<Hit>& hit, int level, int node, RayCounts& counts,
                             Visit& visit) const {
  if (!hit) {
    visit.miss(node, ray);
    return background_radiance(scene_.desc(), ray.dir);
  }
  const SurfaceHit sh = surface_hit(scene_, ray, *hit);
  const LocalShading s = shade_local(scene_, sh, ray.dir);
  return shade_lit_node(ray, *hit, sh, s, visible_lights(sh, s.lit, counts), level, node, counts, visit);
}

template <class Visit>
glm::vec3 Tracer::shade_lit_node(const Ray& ray, const Hit& hit, const SurfaceHit& sh, const LocalShading& s,
                                 LightMask visible, int level, int node, RayCounts& counts, Visit& visit) const {
  const std::uint8_t spawned = children(s, level);
  visit.hit(node, ray, hit, sh, s, visible, spawned);
  glm::vec3 reflected{0.0f}, refracted{0.0f};
  if (spawned & kReflectedChild) {
    ++counts.reflected;
    if (log_) log_->intersect.push_back(s.reflected);
    reflected = shade_node(s.reflected, intersect(set_.handle(), s.reflected), level + 1, 2 * node + 1, counts, visit);
  }
  if (spawned & kRefractedChild) {
    ++counts.refracted;
    if (log_) log_->intersect.push_back(s.refracted);
    refracted = shade_node(s.refracted, intersect(set_.handle(), s.refracted), level + 1, 2 * node + 2, counts, visit);
  }
  return combine(s, visible, reflected, refracted);
}

}  // namespace splitray
