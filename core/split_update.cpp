#include "core/split_update.h"

#include <algorithm>
#include <cmath>

#include <tbb/enumerable_thread_specific.h>

#include "core/camera.h"
#include "core/culling.h"
#include "core/error.h"

namespace splitray {

UpdateStats& UpdateStats::operator+=(const UpdateStats& o) {
  o_tests += o.o_tests;
  retraced += o.retraced;
  rebuilt += o.rebuilt;
  o_pixels += o.o_pixels;
  updated_pixels += o.updated_pixels;
  tested_pixels += o.tested_pixels;
  tiles_tested += o.tiles_tested;
  return *this;
}

namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

void count_kind(RayCounts& c, int node) {
  if (node == 0)
    ++c.primary;
  else if (node % 2 == 1)
    ++c.reflected;
  else
    ++c.refracted;
}

// Which of a pixel's stored rays O may meet: the reflected and refracted segments, and the
// shadow rays to each light. First from the tile's beams, then from the block's.
struct Reach {
  bool segments = false;
  LightMask shadows = 0;
  bool any() const { return segments || shadows != 0; }
};

Reach beams_reach(std::span<const Beam> beams, const Bounds& o_box, const Reach& within) {
  Reach r;
  r.segments = within.segments && beams[0].may_hit(o_box);
  for (std::size_t l = 1; l < beams.size(); ++l)
    if (((within.shadows >> (l - 1)) & 1u) && beams[l].may_hit(o_box)) r.shadows |= LightMask{1} << (l - 1);
  return r;
}

constexpr Reach kReachAll{true, ~LightMask{0}};

// Calls f(beam, org, dir, smax, position_margin, dir_margin) for each approximate stored
// ray of a pixel's tree that O could change, of the kinds `reach` allows, widened by the
// cull margins (beam 0: a reflected or refracted segment; 1 + l: a shadow ray to light
// l); stops and returns true as soon as f does. The one description of a stored tree's
// rays for culling: the per-pixel test and the blocks' bounds both walk it.
template <class F>
bool for_each_stored_ray(const Scene& scene, const GBuffer& g, const TreeAt& at, const Ray& primary, const Reach& reach,
                         F&& f) {
  if (g.object[at.first] == GBuffer::kMiss) return false;
  const float eps = kCullEpsilons * scene.epsilon();
  const auto& lights = scene.lights();
  auto shadows = [&](std::size_t node, const glm::vec3& pos, float path) {
    const LightMask visible = g.visible[node] & scene.shadowed_lights() & reach.shadows;
    for (int l = 0; visible >> l; ++l) {
      if (!((visible >> l) & 1u)) continue;
      // To a point light the direction is light - origin, as uncertain as the origin; a
      // directional light's is exact.
      const float m = kCullMargin * path + eps;
      const Light& light = lights[l];
      const bool point = light.type == Light::Type::Point;
      const glm::vec3 dir = point ? light.position - pos : -glm::normalize(light.direction);
      if (f(1 + l, pos, dir, point ? 1.0f : kInf, m, point ? m : 1e-6f)) return true;
    }
    return false;
  };
  // The nodes whose children are still to come, depth-first: at most one a level.
  struct Open {
    glm::vec3 pos;
    float path;
    int pending;
  };
  Open open[kMaxDepth + 1];
  int top = 0;
  // The primary's hit is exact (its t is stored as a float, its ray rebuilt bit for bit), so
  // only the approximate segments after it add to a position's uncertainty (`path`).
  const float t0 = g.primary_t[at.pixel];
  open[top++] = {primary.org + t0 * primary.dir, 0.0f, child_count(g.children[at.first])};
  if (shadows(at.first, open[0].pos, 0.0f)) return true;
  for (std::size_t node = at.first + 1; top > 0;) {
    if (open[top - 1].pending == 0) {
      --top;
      continue;
    }
    --open[top - 1].pending;
    const Open parent = open[top - 1];
    const std::uint16_t obj = g.object[node];
    const glm::vec3 dir = decode_oct(g.dir_oct[node - at.shift]);
    const float t = obj == GBuffer::kMiss ? kInf : decode_half(g.t_half[node - at.shift]);
    const float length = parent.path + (std::isinf(t) ? 0.0f : t);
    if (reach.segments && f(0, parent.pos, dir, t, kCullMargin * length + eps, kDirMargin)) return true;
    if (obj != GBuffer::kMiss) {
      const glm::vec3 pos = parent.pos + t * dir;
      if (shadows(node, pos, length)) return true;
      if (g.children[node]) open[top++] = {pos, length, child_count(g.children[node])};
    }
    ++node;
  }
  return false;
}

// May O change anything of a pixel's stored tree, besides its primary ray? Every stored
// ray tested as a Beam of the one segment with its margins would be (segment_may_hit).
bool tree_may_change(const Scene& scene, const GBuffer& g, const TreeAt& at, const Ray& primary,
                     const Bounds& target, const Reach& reach) {
  return for_each_stored_ray(scene, g, at, primary, reach,
                             [&](int, const glm::vec3& org, const glm::vec3& dir, float smax, float pm, float dm) {
                               return segment_may_hit(org, dir, smax, pm, dm, target);
                             });
}

// A tile's pixels in blocks of 4x4: the bounds of a block's stored rays are far tighter
// than its tile's (one reflection's directions, one patch of surface under the sun), so
// most pixels of a tile that O's bounds touch are passed over without a test.
constexpr int kBlockSize = 4;
constexpr int kBlocksAlong = kTileSize / kBlockSize;
constexpr int kBlocksPerTile = kBlocksAlong * kBlocksAlong;
static_assert(kTileSize % kBlockSize == 0);
constexpr int block_of(int dx, int dy) { return dy / kBlockSize * kBlocksAlong + dx / kBlockSize; }

void build_blocks(const Scene& scene, const GBuffer& g, const CameraRays& rays, std::size_t tile,
                  SplitFrame::TileBlocks& out) {
  const TileRect r = tile_rect(g.width(), g.height(), tile);
  const int per_block = g.beams_per_tile();
  out.first.clear();
  out.beams.assign(static_cast<std::size_t>(kBlocksPerTile * per_block), Beam{});
  g.for_each_tree(tile, [&](const TreeAt& at) {
    out.first.push_back(static_cast<std::uint32_t>(at.first));
    Beam* block = &out.beams[static_cast<std::size_t>(block_of(at.x - r.x0, at.y - r.y0) * per_block)];
    for_each_stored_ray(scene, g, at, rays.primary(at.x, at.y), kReachAll,
                        [&](int beam, const glm::vec3& org, const glm::vec3& dir, float smax, float pm, float dm) {
                          block[beam].add_segment(org, dir, smax, pm, dm);
                          return false;
                        });
  });
  out.built = true;
}

// Rebuilds one pixel's tree exactly: R's hits from their objects alone, every segment and
// R-visible shadow ray tested against O, subtrees that O cuts re-traced against the
// whole scene. Sums in the same order as the full trace.
struct Evaluator {
  const Scene& scene;
  const GBuffer& g;
  const InstanceSet& o;
  const Tracer& full;
  const Bounds& o_box;
  UpdateStats& stats;
  bool changed = false;

  bool o_may_meet(const Ray& ray, float tfar) const { return ray_may_hit(ray.org, ray.dir, ray.tnear, tfar, o_box); }

  // The radiance of stored node `node` (heap number `heap`, for the ray counts), along
  // `ray`; `next` becomes the node after its subtree.
  glm::vec3 eval(std::size_t node, int heap, const Ray& ray, int level, const std::optional<Hit>* o_hit_known,
                 std::size_t& next) {
    const std::uint16_t obj = g.object[node];
    std::optional<Hit> r_hit;
    if (obj != GBuffer::kMiss) {
      ++stats.rebuilt;
      r_hit = intersect(scene.solo(obj).handle(), ray);
      // A frame from elsewhere may disagree with the scene where decoding could not tell.
      if (!r_hit) throw Error("a stored ray no longer hits object " + std::to_string(obj) + ": stale G-buffer");
    }
    const float t_r = r_hit ? r_hit->t : kInf;
    std::optional<Hit> o_hit;
    if (o_hit_known) {
      o_hit = *o_hit_known;
    } else if (o_may_meet(ray, t_r)) {
      count_kind(stats.o_tests, heap);
      o_hit = intersect(o.handle(), ray);
    }
    if (o_hit && o_hit->t < t_r) {
      changed = true;
      next = g.subtree_end(node);
      NoVisit none;
      return full.shade_node(ray, o_hit, level, heap, stats.retraced, none);
    }
    next = node + 1;
    if (!r_hit) return background_radiance(scene.desc(), ray.dir);

    const SurfaceHit sh = surface_hit(scene, ray, *r_hit);
    const LocalShading s = shade_local(scene, sh, ray.dir);
    LightMask visible = g.visible[node] & s.lit;
    const LightMask testable = visible & scene.shadowed_lights();  // O cannot block the others
    for (int l = 0; testable >> l; ++l) {
      if (!((testable >> l) & 1u)) continue;
      const Ray shadow = shadow_ray(scene, sh, l);
      if (!o_may_meet(shadow, shadow.tfar)) continue;
      ++stats.o_tests.shadow;
      if (occluded(o.handle(), shadow)) {
        visible &= ~(LightMask{1} << l);
        changed = true;
      }
    }
    const std::uint8_t spawned = full.children(s, level);
    if (spawned != g.children[node])
      throw Error("the G-buffer's tree does not branch where the shading does: stale G-buffer");
    glm::vec3 reflected{0.0f}, refracted{0.0f};
    if (spawned & kReflectedChild) reflected = eval(next, 2 * heap + 1, s.reflected, level + 1, nullptr, next);
    if (spawned & kRefractedChild) refracted = eval(next, 2 * heap + 2, s.refracted, level + 1, nullptr, next);
    return combine(s, visible, reflected, refracted);
  }
};

}  // namespace

SplitFrame::SplitFrame(Scene& scene, std::shared_ptr<const GBuffer> gbuffer) : scene_(scene) {
  reset(std::move(gbuffer));
}

void SplitFrame::reset(std::shared_ptr<const GBuffer> gbuffer) {
  if (!gbuffer) throw Error("no G-buffer");
  if (!o_set_ || o_set_->members() != gbuffer->state.selection) {
    if (o_set_) scene_.release_set(*o_set_);
    o_set_ = nullptr;
    o_set_ = &scene_.make_set(gbuffer->state.selection);
  }
  g_ = std::move(gbuffer);
  if (frame_.width() != g_->width() || frame_.height() != g_->height()) frame_ = Image(g_->width(), g_->height());
  std::copy(g_->radiance.begin(), g_->radiance.end(), frame_.pixels().begin());
  classes_.assign(g_->pixels(), PixelClass::Reused);
  dirty_.resize(g_->tiles());
  for (auto& d : dirty_) d.clear();
  blocks_.resize(g_->tiles());
  for (auto& b : blocks_) b.built = false;
}

SplitFrame::~SplitFrame() {
  if (o_set_) scene_.release_set(*o_set_);
}

UpdateStats SplitFrame::update() {
  if (!g_) throw Error("the frame has no G-buffer: reset it after a precompute");
  const GBuffer& g = *g_;
  const ViewState& st = g.state;
  if (!st.serves(scene_, st.camera, st.width, st.height, st.depth, st.selection))
    throw Error("the G-buffer was computed for another state of R: precompute again");

  Bounds o_box;
  for (ObjectId id : st.selection) o_box.add(scene_.world_bounds(id));
  o_box = expanded(o_box, kCullEpsilons * scene_.epsilon());

  const CameraRays rays(st.camera, st.width, st.height);
  // O's rectangle on screen; all of it if O reaches behind the eye.
  const PixelRect o_rect = screen_rect(rays, o_box);

  const Tracer full(scene_, st.depth);
  tbb::enumerable_thread_specific<UpdateStats> local;
  for_each_tile(st.width, st.height, [&](int x0, int y0, int x1, int y1) {
    UpdateStats& stats = local.local();
    const std::size_t tile = tile_index(st.width, x0, y0);
    for (std::uint32_t p : dirty_[tile]) {
      frame_.pixels()[p] = g.radiance[p];
      classes_[p] = PixelClass::Reused;
    }
    dirty_[tile].clear();
    if (o_box.empty()) return;

    const bool in_rect = x0 < o_rect.x1 && x1 > o_rect.x0 && y0 < o_rect.y1 && y1 > o_rect.y0;
    const Reach reach = beams_reach(g.tile(tile), o_box, kReachAll);
    if (!in_rect && !reach.any()) return;
    ++stats.tiles_tested;

    // Which of each block's stored rays O may meet; none where the tile's cannot.
    Reach block_reach[kBlocksPerTile] = {};
    const std::uint32_t* first = nullptr;  // each pixel's first node, in tile order
    if (reach.any()) {
      TileBlocks& blocks = blocks_[tile];
      if (!blocks.built) build_blocks(scene_, g, rays, tile, blocks);
      const std::span<const Beam> beams = blocks.beams;
      const std::size_t per_block = static_cast<std::size_t>(g.beams_per_tile());
      for (int b = 0; b < kBlocksPerTile; ++b)
        block_reach[b] = beams_reach(beams.subspan(b * per_block, per_block), o_box, reach);
      first = blocks.first.data();
    }

    Evaluator ev{scene_, g, *o_set_, full, o_box, stats};
    const TileRect r = tile_rect(st.width, st.height, tile);
    std::size_t i = 0;  // the pixel's place in the tile
    for (int y = y0; y < y1; ++y)
      for (int x = x0; x < x1; ++x, ++i) {
        const Reach& may = block_reach[block_of(x - x0, y - y0)];
        const bool in_o_rect = o_rect.contains(x, y);
        if (!in_o_rect && !may.any()) continue;
        const std::size_t p = static_cast<std::size_t>(y) * st.width + x;
        const Ray ray = rays.primary(x, y);
        const float t_r = g.primary_t[p];
        std::optional<Hit> o_hit;
        if (in_o_rect && ray_may_hit(ray.org, ray.dir, ray.tnear, t_r, o_box)) {
          ++stats.o_tests.primary;
          o_hit = intersect(o_set_->handle(), ray);
          if (o_hit && o_hit->t < t_r) {
            NoVisit none;
            frame_.pixels()[p] = full.shade_node(ray, o_hit, 0, 0, stats.retraced, none);
            classes_[p] = PixelClass::Object;
            dirty_[tile].push_back(static_cast<std::uint32_t>(p));
            ++stats.o_pixels;
            continue;
          }
        }
        if (!may.any()) continue;
        const TreeAt at{x, y, p, first[i], r.first_pixel + i + 1};
        if (!tree_may_change(scene_, g, at, ray, o_box, may)) continue;
        ++stats.tested_pixels;
        ev.changed = false;
        std::size_t next = 0;
        const glm::vec3 value = ev.eval(at.first, 0, ray, 0, &o_hit, next);
        if (!ev.changed) continue;
        frame_.pixels()[p] = value;
        classes_[p] = PixelClass::Updated;
        dirty_[tile].push_back(static_cast<std::uint32_t>(p));
        ++stats.updated_pixels;
      }
  });
  UpdateStats total;
  for (const UpdateStats& s : local) total += s;
  return total;
}

Image SplitFrame::debug_image() const {
  Image out(frame_.width(), frame_.height());
  const glm::vec3 colours[3] = {{0.25f, 0.25f, 0.25f}, {0.1f, 0.45f, 1.0f}, {1.0f, 0.55f, 0.05f}};
  for (std::size_t i = 0; i < classes_.size(); ++i) out.pixels()[i] = colours[static_cast<int>(classes_[i])];
  return out;
}

}  // namespace splitray
