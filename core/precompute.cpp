#include "precompute.h"

#include <algorithm>

#include <tbb/enumerable_thread_specific.h>

#include "error.h"

namespace splitray {

namespace {

// Writes one pixel's tree into the G-buffer and grows its tile's bounds.
struct RecordPixel {
  const Scene& scene;
  const GBuffer& g;
  GBufferLayers& out;
  Beam* tile;  // the pixel's tile's beams: [0] secondary, [1 + l] shadow rays to light l
  std::size_t p;

  void miss(int node, const Ray& ray) {
    out.object[g.at(node, p)] = GBuffer::kMiss;
    if (node == 0) {
      out.primary_t[p] = std::numeric_limits<float>::infinity();
      return;
    }
    out.dir_oct[g.at_secondary(node, p)] = encode_oct(ray.dir);
    out.t_half[g.at_secondary(node, p)] = encode_half(std::numeric_limits<float>::infinity());
    tile[0].add(ray.org, ray.dir, std::numeric_limits<float>::infinity());
  }

  void hit(int node, const Ray& ray, const Hit& hit, const SurfaceHit& surface, const LocalShading&,
           LightMask visible) {
    out.object[g.at(node, p)] = static_cast<std::uint16_t>(hit.object);
    out.visible[g.at(node, p)] = static_cast<std::uint16_t>(visible);
    if (node == 0) {
      out.primary_t[p] = hit.t;
    } else {
      out.dir_oct[g.at_secondary(node, p)] = encode_oct(ray.dir);
      out.t_half[g.at_secondary(node, p)] = encode_half(hit.t);
      tile[0].add(ray.org, ray.dir, hit.t);
    }
    // Only shadow rays that O could block need a beam: lights without shadows have none.
    const glm::vec3 origin = shadow_origin(scene, surface);
    const LightMask traced = visible & scene.shadowed_lights();
    for (int l = 0; traced >> l; ++l)
      if ((traced >> l) & 1u) add_shadow_ray(tile[1 + l], scene.lights()[l], origin);
  }
};

}  // namespace

std::vector<ObjectId> normalise_selection(const Scene& scene, std::vector<ObjectId> selection) {
  std::sort(selection.begin(), selection.end());
  selection.erase(std::unique(selection.begin(), selection.end()), selection.end());
  for (ObjectId id : selection)
    if (id >= scene.object_count()) throw Error("selected object id " + std::to_string(id) + " out of range");
  return selection;
}

std::shared_ptr<GBuffer> precompute(Scene& scene, const Camera& camera, int width, int height, int depth,
                                    std::vector<ObjectId> selection, RayCounts* counts, std::shared_ptr<GBuffer> recycle) {
  if (depth < 0 || depth > kMaxSplitDepth)
    throw Error("the split path stores ray trees to depth " + std::to_string(kMaxSplitDepth) + " at most, got " +
                std::to_string(depth));
  if (scene.object_count() > GBuffer::kMaxObjects)
    throw Error("the split path supports at most " + std::to_string(GBuffer::kMaxObjects) + " objects");
  selection = normalise_selection(scene, std::move(selection));

  auto g = std::make_shared<GBuffer>();
  if (recycle && recycle.use_count() == 1 && recycle->layers && recycle->layers.use_count() == 1)
    g->layers = std::move(recycle->layers);
  else
    g->layers = std::make_shared<GBufferLayers>();
  g->state = {camera, width, height, depth, selection, {}};
  for (ObjectId id = 0; id < scene.object_count(); ++id) g->state.transforms.push_back(scene.transform(id));
  g->nodes = node_count(depth);
  g->tiles_x = tiles_along(width);
  g->tiles_y = tiles_along(height);
  g->light_count = static_cast<int>(scene.lights().size());
  const std::size_t n = static_cast<std::size_t>(width) * height;
  const LayerShape shape{n, n * g->nodes, g->tiles(), static_cast<std::size_t>(g->light_count)};
  // Left uninitialised here; each tile initialises its own pixels below.
  GBufferLayers& out = *g->layers;
  visit_layers(*g, out, [&](int layer, auto& view, auto& storage) {
    storage.resize(shape.elements(layer));
    view = storage;
  });

  std::vector<ObjectId> rest;
  for (ObjectId id = 0; id < scene.object_count(); ++id)
    if (!std::binary_search(selection.begin(), selection.end(), id)) rest.push_back(id);
  const InstanceSet& r_set = scene.make_set(rest);
  const Tracer tracer(scene, r_set, depth);
  const CameraRays rays(camera, width, height);
  const float margin = kCullEpsilons * scene.epsilon();

  tbb::enumerable_thread_specific<RayCounts> local;
  for_each_tile(width, height, [&](int x0, int y0, int x1, int y1) {
    RayCounts& c = local.local();
    const std::size_t t = tile_index(width, x0, y0);
    Beam* tile = &out.tile_beams[t * g->beams_per_tile()];
    std::fill(tile, tile + g->beams_per_tile(), Beam{});
    for (int y = y0; y < y1; ++y)
      for (int x = x0; x < x1; ++x) {
        const std::size_t p = static_cast<std::size_t>(y) * width + x;
        // Every entry is written: a recycled buffer must not carry old contents on.
        for (int node = 0; node < g->nodes; ++node) {
          out.object[g->at(node, p)] = GBuffer::kUntraced;
          out.visible[g->at(node, p)] = 0;
          if (node > 0) {
            out.dir_oct[g->at_secondary(node, p)] = 0;
            out.t_half[g->at_secondary(node, p)] = 0;
          }
        }
        const Ray ray = rays.primary(x, y);
        ++c.primary;
        RecordPixel record{scene, *g, out, tile, p};
        out.radiance[p] = tracer.shade_node(ray, intersect(r_set.handle(), ray), 0, 0, c, record);
      }
    // The stored segments are exact; the margin covers the rounding of their end points.
    for (int b = 0; b < g->beams_per_tile(); ++b) tile[b].widen(margin, 1e-6f);
  });
  scene.release_set(r_set);
  if (counts)
    for (const RayCounts& c : local) *counts += c;
  return g;
}

}  // namespace splitray
