#include "core/precompute.h"

#include <algorithm>
#include <limits>

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include "core/error.h"

namespace splitray {

namespace {

// Appends one pixel's tree to its tile's nodes, depth-first, and grows the tile's bounds.
struct RecordPixel {
  const Scene& scene;
  TileNodes& out;
  Beam* tile;  // the pixel's tile's beams: [0] secondary, [1 + l] shadow rays to light l
  float& primary_t;

  void miss(int node, const Ray& ray) {
    out.object.push_back(GBuffer::kMiss);
    out.visible.push_back(0);
    out.children.push_back(0);
    if (node == 0) {
      primary_t = std::numeric_limits<float>::infinity();
      return;
    }
    out.dir_oct.push_back(encode_oct(ray.dir));
    out.t_half.push_back(encode_half(std::numeric_limits<float>::infinity()));
    tile[0].add(ray.org, ray.dir, std::numeric_limits<float>::infinity());
  }

  void hit(int node, const Ray& ray, const Hit& hit, const SurfaceHit& surface, const LocalShading&,
           LightMask visible, std::uint8_t children) {
    out.object.push_back(static_cast<std::uint16_t>(hit.object));
    out.visible.push_back(static_cast<std::uint16_t>(visible));
    out.children.push_back(children);
    if (node == 0) {
      primary_t = hit.t;
    } else {
      out.dir_oct.push_back(encode_oct(ray.dir));
      out.t_half.push_back(encode_half(hit.t));
      tile[0].add(ray.org, ray.dir, hit.t);
    }
    // Only shadow rays that O could block need a beam: lights without shadows have none.
    const glm::vec3 origin = shadow_origin(scene, surface);
    const LightMask traced = visible & scene.shadowed_lights();
    for (int l = 0; traced >> l; ++l)
      if ((traced >> l) & 1u) add_shadow_ray(tile[1 + l], scene.lights()[l], origin);
  }
};

template <class T>
void copy_into(const Layer<T>& from, Layer<T>& to, std::size_t at) {
  std::copy(from.begin(), from.end(), to.begin() + static_cast<std::ptrdiff_t>(at));
}

}  // namespace

std::vector<ObjectId> normalise_selection(const Scene& scene, std::vector<ObjectId> selection) {
  std::sort(selection.begin(), selection.end());
  selection.erase(std::unique(selection.begin(), selection.end()), selection.end());
  for (ObjectId id : selection)
    if (id >= scene.object_count()) throw Error("selected object id " + std::to_string(id) + " out of range");
  return selection;
}

std::shared_ptr<GBuffer> precompute(Scene& scene, const Camera& camera, int width, int height, int depth,
                                    std::vector<ObjectId> selection, RayCounts* counts, std::shared_ptr<GBuffer> recycle,
                                    TileRows rows, const std::atomic<bool>* cancel) {
  if (!rows.valid(height))
    throw Error("tile rows " + std::to_string(rows.first) + ".." + std::to_string(rows.end_of(height)) +
                " are not a band of a view " + std::to_string(height) + " pixels high");
  if (depth < 0 || depth > kMaxDepth)
    throw Error("ray depth must be in 0.." + std::to_string(kMaxDepth) + ", got " + std::to_string(depth));
  if (scene.object_count() > GBuffer::kMaxObjects)
    throw Error("the split path supports at most " + std::to_string(GBuffer::kMaxObjects) + " objects");
  selection = normalise_selection(scene, std::move(selection));

  auto g = std::make_shared<GBuffer>();
  if (recycle && recycle.use_count() == 1 && recycle->layers && recycle->layers.use_count() == 1)
    g->layers = std::move(recycle->layers);
  else
    g->layers = std::make_shared<GBufferLayers>();
  // The band's pixels are width x band_h from the view's row `top`; with every row, the view.
  const int view_height = height, top = rows.top();
  height = rows.pixel_rows(view_height);
  g->state = {camera, width, height, depth, selection, {}};
  if (!rows.whole(view_height)) {
    g->state.view_height = view_height;
    g->state.band_top = top;
  }
  for (ObjectId id = 0; id < scene.object_count(); ++id) g->state.transforms.push_back(scene.transform(id));
  g->tiles_x = tiles_along(width);
  g->tiles_y = tiles_along(height);
  g->light_count = static_cast<int>(scene.lights().size());
  const std::size_t n = static_cast<std::size_t>(width) * height;
  GBufferLayers& out = *g->layers;
  // Left uninitialised here; each tile writes its own pixels below.
  out.radiance.resize(n);
  out.primary_t.resize(n);
  out.tile_beams.resize(g->tiles() * g->beams_per_tile());
  out.scratch.resize(g->tiles());

  std::vector<ObjectId> rest;
  for (ObjectId id = 0; id < scene.object_count(); ++id)
    if (!std::binary_search(selection.begin(), selection.end(), id)) rest.push_back(id);
  const InstanceSet& r_set = scene.make_set(rest);
  const Tracer tracer(scene, r_set, depth);
  const CameraRays rays(camera, width, view_height);
  const float margin = kCullEpsilons * scene.epsilon();

  // Each tile traces into its own list of nodes; the lists are then laid end to end.
  tbb::enumerable_thread_specific<RayCounts> local;
  auto cancelled = [cancel] { return cancel && cancel->load(std::memory_order_relaxed); };
  for_each_tile(width, height, [&](int x0, int y0, int x1, int y1) {
    if (cancelled()) return;
    RayCounts& c = local.local();
    const std::size_t t = tile_index(width, x0, y0);
    Beam* tile = &out.tile_beams[t * g->beams_per_tile()];
    std::fill(tile, tile + g->beams_per_tile(), Beam{});
    TileNodes& nodes = out.scratch[t];
    for (auto* l : {&nodes.object, &nodes.visible, &nodes.t_half}) l->clear();
    nodes.children.clear();
    nodes.dir_oct.clear();
    for (int y = y0; y < y1; ++y)
      for (int x = x0; x < x1; ++x) {
        const std::size_t p = static_cast<std::size_t>(y) * width + x;
        const Ray ray = rays.primary(x, top + y);
        ++c.primary;
        RecordPixel record{scene, nodes, tile, out.primary_t[p]};
        out.radiance[p] = tracer.shade_node(ray, intersect(r_set.handle(), ray), 0, 0, c, record);
      }
    // The stored segments are exact; the margin covers the rounding of their end points.
    for (int b = 0; b < g->beams_per_tile(); ++b) tile[b].widen(margin, 1e-6f);
  });
  if (cancelled()) {
    scene.release_set(r_set);
    return nullptr;
  }

  out.tile_start.resize(g->tiles() + 1);
  std::size_t total = 0;
  for (std::size_t t = 0; t < g->tiles(); ++t) {
    out.tile_start[t] = static_cast<std::uint32_t>(total);
    total += out.scratch[t].object.size();
    if (total > std::numeric_limits<std::uint32_t>::max())
      throw Error("the ray trees of a " + std::to_string(width) + "x" + std::to_string(height) + " view at depth " +
                  std::to_string(depth) + " exceed 2^32 nodes");
  }
  out.tile_start[g->tiles()] = static_cast<std::uint32_t>(total);
  out.object.resize(total);
  out.visible.resize(total);
  out.children.resize(total);
  out.dir_oct.resize(total - n);
  out.t_half.resize(total - n);
  tbb::parallel_for(std::size_t{0}, g->tiles(), [&](std::size_t t) {
    const TileNodes& from = out.scratch[t];
    const std::size_t at = out.tile_start[t], secondary = at - tile_rect(width, height, t).first_pixel;
    copy_into(from.object, out.object, at);
    copy_into(from.visible, out.visible, at);
    copy_into(from.children, out.children, at);
    copy_into(from.dir_oct, out.dir_oct, secondary);
    copy_into(from.t_half, out.t_half, secondary);
  });
  visit_layers(*g, out, [](int, auto& view, auto& storage) { view = storage; });
  scene.release_set(r_set);
  if (counts)
    for (const RayCounts& c : local) *counts += c;
  return g;
}

}  // namespace splitray
