#include "core/tracer.h"

#include <algorithm>
#include <array>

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

void Tracer::trace_pixels(const CameraRays& rays, std::uint32_t sample, bool packets, const TileRect& rect,
                          Image& image, RayCounts& counts) const {
  const glm::vec2 sub = sample_offset(sample);
  // Alone: one query a ray, as the split path asks. Packets: blocks of 4x2 pixels, a
  // packet each (the tile's edge may cut a block short).
  if (!packets) {
    for (int y = rect.y0; y < rect.y1; ++y)
      for (int x = rect.x0; x < rect.x1; ++x) {
        const Ray ray = rays.primary(x, y, sub);
        ++counts.primary;
        if (log_) log_->intersect.push_back(ray);
        image.at(x, y) = shade(ray, intersect(set_.handle(), ray), 0, counts);
      }
    return;
  }
  constexpr int kBlockW = 4, kBlockH = kPacketSize / kBlockW;
  std::array<Ray, kPacketSize> packet;
  std::array<std::optional<Hit>, kPacketSize> hits;
  std::array<glm::ivec2, kPacketSize> pixel;
  std::array<SurfaceHit, kPacketSize> surface;
  std::array<LocalShading, kPacketSize> local;
  std::array<LightMask, kPacketSize> visible;
  std::array<Ray, kPacketSize> shadow;
  std::array<std::size_t, kPacketSize> lane;
  for (int by = rect.y0; by < rect.y1; by += kBlockH)
    for (int bx = rect.x0; bx < rect.x1; bx += kBlockW) {
      std::size_t n = 0;
      for (int y = by; y < std::min(by + kBlockH, rect.y1); ++y)
        for (int x = bx; x < std::min(bx + kBlockW, rect.x1); ++x) {
          pixel[n] = {x, y};
          packet[n++] = rays.primary(x, y, sub);
        }
      intersect_packet(set_.handle(), std::span(packet).first(n), std::span(hits).first(n));
      // The hits shaded, then their shadow rays a packet a light, then each pixel's tree on.
      LightMask wanted = 0;
      for (std::size_t i = 0; i < n; ++i) {
        ++counts.primary;
        if (log_) log_->intersect.push_back(packet[i]);
        if (!hits[i]) continue;
        surface[i] = surface_hit(scene_, packet[i], *hits[i]);
        local[i] = shade_local(scene_, surface[i], packet[i].dir);
        visible[i] = local[i].lit & ~scene_.shadowed_lights();  // lights without shadows reach them
        wanted |= local[i].lit & scene_.shadowed_lights();
      }
      for (int l = 0; wanted >> l; ++l) {
        if (!((wanted >> l) & 1u)) continue;
        std::size_t m = 0;
        for (std::size_t i = 0; i < n; ++i)
          if (hits[i] && ((local[i].lit >> l) & 1u)) {
            lane[m] = i;
            shadow[m++] = shadow_ray(scene_, surface[i], l);
          }
        counts.shadow += m;
        if (log_) log_->occluded.insert(log_->occluded.end(), shadow.begin(), shadow.begin() + static_cast<std::ptrdiff_t>(m));
        const std::uint32_t blocked = occluded_packet(set_.handle(), std::span(shadow).first(m));
        for (std::size_t k = 0; k < m; ++k)
          if (!((blocked >> k) & 1u)) visible[lane[k]] |= LightMask{1} << l;
      }
      NoVisit none;
      for (std::size_t i = 0; i < n; ++i)
        image.at(pixel[i].x, pixel[i].y) =
            hits[i] ? shade_lit_node(packet[i], *hits[i], surface[i], local[i], visible[i], 0, 0, counts, none)
                    : shade(packet[i], std::nullopt, 0, counts);
    }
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

// Sample 0, the pixel centre, is the split path's: its rays are asked alone, as the split
// path asks them, so that a packet's choice at a crack or a tie (query.h) cannot tell the
// full trace from a split frame. The other samples' rays go in packets.
bool Tracer::render(const Camera& camera, Image& image, RayCounts* counts, std::uint32_t sample,
                    const std::atomic<bool>* cancel) const {
  return render(camera, image, counts, sample, sample != 0, cancel);
}

void Tracer::render_approximate(const Camera& camera, Image& image, RayCounts* counts) const {
  render(camera, image, counts, 0, true, nullptr);
}

bool Tracer::render(const Camera& camera, Image& image, RayCounts* counts, std::uint32_t sample, bool packets,
                    const std::atomic<bool>* cancel) const {
  const int width = image.width(), height = image.height();
  const CameraRays rays(camera, width, height);
  tbb::enumerable_thread_specific<RayCounts> local;
  auto cancelled = [cancel] { return cancel && cancel->load(std::memory_order_relaxed); };
  for_each_tile(width, height, [&](int x0, int y0, int x1, int y1) {
    if (cancelled()) return;
    trace_pixels(rays, sample, packets, {x0, y0, x1, y1, 0}, image, local.local());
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
      trace_pixels(rays, sample, sample != 0, tile_rect(width, height, tiles[i]), image, c);
    }
  });
  if (counts)
    for (const RayCounts& c : local) *counts += c;
}

}  // namespace splitray
