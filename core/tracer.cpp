#include "core/tracer.h"

#include <tbb/enumerable_thread_specific.h>

#include "core/error.h"

namespace splitray {

Tracer::Tracer(const Scene& scene, const InstanceSet& set, int depth) : scene_(scene), set_(set), depth_(depth) {
  if (depth < 0 || depth > kMaxDepth)
    throw Error("ray depth must be in 0.." + std::to_string(kMaxDepth) + ", got " + std::to_string(depth));
}

LightMask Tracer::visible_lights(const SurfaceHit& hit, LightMask lit, RayCounts& counts) const {
  // Lights without shadows reach every point they light.
  LightMask visible = lit & ~scene_.shadowed_lights();
  lit &= scene_.shadowed_lights();
  for (int l = 0; lit >> l; ++l) {
    if (!((lit >> l) & 1u)) continue;
    ++counts.shadow;
    const Ray ray = shadow_ray(scene_, hit, l);
    if (log_) log_->occluded.push_back(ray);
    if (!occluded(set_.handle(), ray)) visible |= LightMask{1} << l;
  }
  return visible;
}

glm::vec3 Tracer::trace(const Ray& ray, int level, RayCounts& counts) const {
  if (log_) log_->intersect.push_back(ray);
  return shade(ray, intersect(set_.handle(), ray), level, counts);
}

glm::vec3 Tracer::shade(const Ray& ray, const std::optional<Hit>& hit, int level, RayCounts& counts) const {
  NoVisit none;
  return shade_node(ray, hit, level, 0, counts, none);
}

Image Tracer::render(const Camera& camera, int width, int height, RayCounts* counts, std::uint32_t sample) const {
  Image image(width, height);
  render(camera, image, counts, sample);
  return image;
}

Image Tracer::render_spp(const Camera& camera, int width, int height, int spp, RayCounts* counts) const {
  if (spp < 1) throw Error("samples per pixel must be at least 1, got " + std::to_string(spp));
  Image pass(width, height);
  Accumulation mean;
  for (int k = 0; k < spp; ++k) {
    render(camera, pass, counts, static_cast<std::uint32_t>(k));
    mean.add(pass);
  }
  return mean.mean();
}

bool Tracer::render(const Camera& camera, Image& image, RayCounts* counts, std::uint32_t sample,
                    const std::atomic<bool>* cancel) const {
  const int width = image.width(), height = image.height();
  const CameraRays rays(camera, width, height);
  const glm::vec2 sub = sample_offset(sample);
  tbb::enumerable_thread_specific<RayCounts> local;
  auto cancelled = [cancel] { return cancel && cancel->load(std::memory_order_relaxed); };
  for_each_tile(width, height, [&](int x0, int y0, int x1, int y1) {
    if (cancelled()) return;
    RayCounts& c = local.local();
    for (int y = y0; y < y1; ++y)
      for (int x = x0; x < x1; ++x) {
        const Ray ray = rays.primary(x, y, sub);
        ++c.primary;
        if (log_) log_->intersect.push_back(ray);
        image.at(x, y) = shade(ray, intersect(set_.handle(), ray), 0, c);
      }
  });
  if (counts)
    for (const RayCounts& c : local) *counts += c;
  return !cancelled();
}

void Tracer::render_tiles(const Camera& camera, Image& image, std::span<const std::uint32_t> tiles,
                          RayCounts* counts, std::uint32_t sample) const {
  const int width = image.width(), height = image.height();
  const CameraRays rays(camera, width, height);
  const glm::vec2 sub = sample_offset(sample);
  tbb::enumerable_thread_specific<RayCounts> local;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, tiles.size(), 1), [&](const tbb::blocked_range<std::size_t>& r) {
    RayCounts& c = local.local();
    for (std::size_t i = r.begin(); i != r.end(); ++i) {
      const TileRect t = tile_rect(width, height, tiles[i]);
      for (int y = t.y0; y < t.y1; ++y)
        for (int x = t.x0; x < t.x1; ++x) {
          const Ray ray = rays.primary(x, y, sub);
          ++c.primary;
          image.at(x, y) = shade(ray, intersect(set_.handle(), ray), 0, c);
        }
    }
  });
  if (counts)
    for (const RayCounts& c : local) *counts += c;
}

}  // namespace splitray
