#include "core/split_update.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <string>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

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

// O's bounds, for culling: their union, and each object's where O has few. A door and its
// handle: the union holds a slab of empty air along the door's face, which rays that
// graze the face cross.
struct OBounds {
  static constexpr std::size_t kMaxParts = 8;  // beyond: the union alone, lest tests multiply
  Bounds all;
  std::vector<Bounds> parts;  // empty: the union alone

  OBounds(const Scene& scene, const std::vector<ObjectId>& selection) {
    const float by = kCullEpsilons * scene.epsilon();
    for (ObjectId id : selection) {
      const Bounds b = expanded(scene.world_bounds(id), by);
      all.add(b);
      if (!b.empty()) parts.push_back(b);
    }
    if (parts.size() < 2 || parts.size() > kMaxParts) parts.clear();
  }
  // Whether `may_hit(box)` holds for the union and for one part.
  template <class Test>
  bool may(Test&& may_hit) const {
    if (!may_hit(all)) return false;
    if (parts.empty()) return true;
    for (const Bounds& b : parts)
      if (may_hit(b)) return true;
    return false;
  }
};

// First from the tile's beams, then from the block's, then from each of the pixel's rays.
using Reach = SplitFrame::Reach;

Reach beams_reach(std::span<const Beam> beams, const OBounds& o, const Reach& within) {
  Reach r;
  auto beam_may_hit = [&](const Beam& beam) { return o.may([&](const Bounds& b) { return beam.may_hit(b); }); };
  r.segments = within.segments && beam_may_hit(beams[0]);
  for (std::size_t l = 1; l < beams.size(); ++l)
    if (((within.shadows >> (l - 1)) & 1u) && beam_may_hit(beams[l])) r.shadows |= LightMask{1} << (l - 1);
  return r;
}

constexpr Reach kReachAll{true, ~LightMask{0}};

// Calls f(beam, deep, org, dir, smax, position_margin, dir_margin) for each approximate
// stored ray of a pixel's tree that O could change, widened by the cull margins (beam 0: a
// reflected or refracted segment; 1 + l: a shadow ray to light l; deep: from a hit after the
// primary's). The one description of
// a stored tree's rays for culling: the blocks' bounds and each pixel's decoded rays
// (TileBlocks) come from it.
template <class F>
void for_each_stored_ray(const Scene& scene, const GBuffer& g, const TreeAt& at, const Ray& primary, F&& f) {
  if (g.object[at.first] == GBuffer::kMiss) return;
  const float eps = kCullEpsilons * scene.epsilon();
  const auto& lights = scene.lights();
  auto shadows = [&](std::size_t node, const glm::vec3& pos, float path, bool deep) {
    const LightMask visible = g.visible[node] & scene.shadowed_lights();
    for (int l = 0; visible >> l; ++l) {
      if (!((visible >> l) & 1u)) continue;
      // To a point light the direction is light - origin, as uncertain as the origin; a
      // directional light's is exact.
      const float m = kCullMargin * path + eps;
      const Light& light = lights[l];
      const bool point = light.type == Light::Type::Point;
      const glm::vec3 dir = point ? light.position - pos : -glm::normalize(light.direction);
      f(1 + l, deep, pos, dir, point ? 1.0f : kInf, m, point ? m : 1e-6f);
    }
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
  shadows(at.first, open[0].pos, 0.0f, false);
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
    const bool deep = top > 1;
    f(0, deep, parent.pos, dir, t, kCullMargin * length + eps, kDirMargin);
    if (obj != GBuffer::kMiss) {
      const glm::vec3 pos = parent.pos + t * dir;
      shadows(node, pos, length, true);
      if (g.children[node]) open[top++] = {pos, length, child_count(g.children[node])};
    }
    ++node;
  }
}

// A tile's pixels in blocks of 4x4: the bounds of a block's stored rays are far tighter
// than its tile's (one reflection's directions, one patch of surface under the sun), so
// most pixels of a tile that O's bounds touch are passed over without a test. (Quads of
// 2x2 within them cost more to test than they spare.) A block's pixels are tested
// together, and their decoded rays lie together: a block that O may reach is read in one
// sweep, one that it cannot is skipped whole.
constexpr int kBlockSize = 4;
constexpr int kBlocksAlong = kTileSize / kBlockSize;
constexpr int kBlocksPerTile = kBlocksAlong * kBlocksAlong;
constexpr int kBlockPixels = kBlockSize * kBlockSize;
static_assert(kTileSize % kBlockSize == 0);
constexpr int block_of(int dx, int dy) { return dy / kBlockSize * kBlocksAlong + dx / kBlockSize; }
// A pixel's place in the tile's blocks, block by block, each in row order.
constexpr int block_order(int dx, int dy) {
  return block_of(dx, dy) * kBlockPixels + dy % kBlockSize * kBlockSize + dx % kBlockSize;
}
// Where block b's beams begin in TileBlocks::beams: per block, the beams of the rays from
// its primaries' hits, then of those from later hits (deep), each set laid out as a tile's.
constexpr std::size_t block_beams(int b, bool deep, int per_block) {
  return static_cast<std::size_t>((2 * b + (deep ? 1 : 0)) * per_block);
}

void build_blocks(const Scene& scene, const GBuffer& g, const CameraRays& rays, std::size_t tile,
                  SplitFrame::TileBlocks& out) {
  const TileRect r = tile_rect(g.width(), g.height(), tile);
  const int per_block = g.beams_per_tile();
  constexpr std::size_t kPixels = kBlocksPerTile * kBlockPixels;
  // Where each tree lies comes from a walk in row order; the rays are laid out block by
  // block. A place outside the image (an edge tile's) holds no tree.
  std::optional<TreeAt> trees[kPixels];
  g.for_each_tree(tile, [&](const TreeAt& at) { trees[block_order(at.x - r.x0, at.y - r.y0)] = at; });
  out.first.assign(kPixels, 0);
  out.ray_start.assign(kPixels + 1, 0);
  out.rays.clear();
  out.beams.assign(static_cast<std::size_t>(kBlocksPerTile * 2 * per_block), Beam{});
  for (std::size_t j = 0; j < kPixels; ++j) {
    out.ray_start[j] = static_cast<std::uint32_t>(out.rays.size());
    if (!trees[j]) continue;
    const TreeAt& at = *trees[j];
    out.first[j] = static_cast<std::uint32_t>(at.first);
    const int b = static_cast<int>(j) / kBlockPixels;
    for_each_stored_ray(
        scene, g, at, rays.primary(at.x, at.y),
        [&](int beam, bool deep, const glm::vec3& org, const glm::vec3& dir, float smax, float pm, float dm) {
          out.beams[block_beams(b, deep, per_block) + static_cast<std::size_t>(beam)].add_segment(org, dir, smax, pm,
                                                                                                 dm);
          out.rays.push_back({org, dir, smax, pm, dm, static_cast<std::uint16_t>(beam), deep});
        });
  }
  out.ray_start[kPixels] = static_cast<std::uint32_t>(out.rays.size());
  out.built = true;
}

// Which of a block's stored rays O may meet: of those from its primaries' hits, and of those
// from later hits.
struct BlockReach {
  Reach from[2];
  bool any() const { return from[0].any() || from[1].any(); }
};

// Which kinds of pixel j's stored rays O may meet (of those `within` allows), besides its
// primary: each stored ray tested as a Beam of the one segment with its margins would be
// (segment_may_hit). What it rules out, no exact ray of the pixel's tree meets either.
Reach stored_reach(const SplitFrame::TileBlocks& blocks, std::size_t j, const BlockReach& block, const OBounds& o) {
  const Reach all{block.from[0].segments || block.from[1].segments, block.from[0].shadows | block.from[1].shadows};
  Reach r;
  for (std::uint32_t k = blocks.ray_start[j]; k < blocks.ray_start[j + 1]; ++k) {
    const SplitFrame::StoredRay& ray = blocks.rays[k];
    const Reach& within = block.from[ray.deep];
    const LightMask bit = ray.beam == 0 ? 0 : LightMask{1} << (ray.beam - 1);
    if (ray.beam == 0 ? !within.segments || r.segments : !(within.shadows & ~r.shadows & bit)) continue;
    const SegmentTest test(ray.org, ray.dir, ray.smax, ray.position_margin, ray.dir_margin);
    if (!o.may([&](const Bounds& target) { return test.may_hit(target); })) continue;
    if (ray.beam == 0)
      r.segments = true;
    else
      r.shadows |= bit;
    if (r.segments == all.segments && r.shadows == all.shadows) break;
  }
  return r;
}

// Rebuilds one pixel's tree exactly, in two passes. The probe follows the stored tree:
// R's hits from their objects alone, each segment and R-visible shadow ray tested against
// O, with the child rays built from the hit's shape alone (reflected_ray, refracted_ray:
// the shading's own rays, bit for bit). Most pixels whose stored rays O's bounds touch
// come out unchanged, and cost no shading. Where O cuts a segment or blocks a shadow ray,
// the shade pass sums the probed nodes as the full trace does, in the same order: subtrees
// that O cuts re-traced against the whole scene.
struct Evaluator {
  const Scene& scene;
  const GBuffer& g;
  const InstanceSet& o;
  const Tracer& full;
  const OBounds& o_bounds;
  UpdateStats& stats;

  // One stored node as probed, in node order (O cuts a subtree: none of it follows).
  struct Probed {
    Ray ray;
    std::optional<Hit> hit;  // O's where it cuts the ray, else R's (none: a miss)
    bool cut = false;
    SurfaceHit surface;      // R's hit, unless cut or a miss
    LightMask blocked = 0;   // R-visible lights whose shadow rays O blocks
    std::size_t node = 0;
    int heap = 0, level = 0;
  };
  std::vector<Probed> probed;
  bool changed = false;

  bool o_may_meet(const Ray& ray, float tfar) const {
    return o_bounds.may([&](const Bounds& b) { return ray_may_hit(ray.org, ray.dir, ray.tnear, tfar, b); });
  }

  [[noreturn]] static void stale(const std::string& why) { throw Error(why + ": stale G-buffer"); }

  // Probes stored node `node` (heap number `heap`, for the ray counts) along `ray`, and
  // its subtree; returns the node after it.
  std::size_t probe(std::size_t node, int heap, const Ray& ray, int level, const std::optional<Hit>* o_hit_known,
                    const Reach& may) {
    const std::uint16_t obj = g.object[node];
    std::optional<Hit> r_hit;
    if (obj != GBuffer::kMiss) {
      ++stats.rebuilt;
      r_hit = intersect(scene.solo(obj).handle(), ray);
      // A frame from elsewhere may disagree with the scene where decoding could not tell.
      if (!r_hit) stale("a stored ray no longer hits object " + std::to_string(obj));
    }
    const float t_r = r_hit ? r_hit->t : kInf;
    std::optional<Hit> o_hit;
    if (o_hit_known) {
      o_hit = *o_hit_known;
    } else if (may.segments && o_may_meet(ray, t_r)) {
      count_kind(stats.o_tests, heap);
      o_hit = intersect(o.handle(), ray);
    }
    const std::size_t at = probed.size();
    probed.push_back({ray, r_hit, false, {}, 0, node, heap, level});
    if (o_hit && o_hit->t < t_r) {
      changed = true;
      probed[at].hit = o_hit;
      probed[at].cut = true;
      return g.subtree_end(node);
    }
    if (!r_hit) return node + 1;

    const SurfaceHit sh = surface_hit(scene, ray, *r_hit);
    // O cannot block lights without shadows, nor those culling rules out.
    const LightMask testable = g.visible[node] & scene.shadowed_lights() & may.shadows;
    LightMask blocked = 0;
    for (int l = 0; testable >> l; ++l) {
      if (!((testable >> l) & 1u)) continue;
      const Ray shadow = shadow_ray(scene, sh, l);
      if (!o_may_meet(shadow, shadow.tfar)) continue;
      ++stats.o_tests.shadow;
      if (occluded(o.handle(), shadow)) blocked |= LightMask{1} << l;
    }
    if (blocked) changed = true;
    probed[at].surface = sh;
    probed[at].blocked = blocked;
    std::size_t next = node + 1;
    const std::uint8_t kids = g.children[node];
    if (kids & kReflectedChild) next = probe(next, 2 * heap + 1, reflected_ray(scene, sh, ray.dir), level + 1, nullptr, may);
    if (kids & kRefractedChild) {
      const std::optional<Ray> refracted = refracted_ray(scene, sh, ray.dir);
      if (!refracted) stale("the G-buffer refracts a ray that reflects totally");
      next = probe(next, 2 * heap + 2, *refracted, level + 1, nullptr, may);
    }
    return next;
  }

  // The radiance of probed node `i`; `i` becomes the probed node after its subtree.
  glm::vec3 shade(std::size_t& i) {
    const Probed& p = probed[i++];
    if (p.cut) {
      NoVisit none;
      return full.shade_node(p.ray, p.hit, p.level, p.heap, stats.retraced, none);
    }
    if (!p.hit) return background_radiance(scene.desc(), p.ray.dir);
    const LocalShading s = shade_local(scene, p.surface, p.ray.dir);
    const LightMask visible = g.visible[p.node] & s.lit & ~p.blocked;
    const std::uint8_t spawned = full.children(s, p.level);
    if (spawned != g.children[p.node]) stale("the G-buffer's tree does not branch where the shading does");
    glm::vec3 reflected{0.0f}, refracted{0.0f};
    if (spawned & kReflectedChild) reflected = shade(i);
    if (spawned & kRefractedChild) refracted = shade(i);
    return combine(s, visible, reflected, refracted);
  }

  // The pixel's radiance with O where it is now, if O changes it (its primary's O hit
  // known: none where O's bounds miss the ray; `may`: which of its other rays O may meet).
  std::optional<glm::vec3> pixel(const TreeAt& at, const Ray& primary, const std::optional<Hit>& o_hit,
                                 const Reach& may) {
    probed.clear();
    changed = false;
    probe(at.first, 0, primary, 0, &o_hit, may);
    if (!changed) return std::nullopt;
    std::size_t i = 0;
    return shade(i);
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

  const OBounds o(scene_, st.selection);

  const CameraRays rays(st.camera, st.width, st.height);
  // O's rectangle on screen; all of it if O reaches behind the eye.
  const PixelRect o_rect = screen_rect(rays, o.all);

  // Every tile: last frame's changes undone, and which of its stored rays' bounds reach
  // O's. O may change a tile that they reach or that O's rectangle covers.
  const std::size_t tiles = g.tiles();
  tile_reach_.resize(tiles);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, tiles, 64), [&](const tbb::blocked_range<std::size_t>& range) {
    for (std::size_t tile = range.begin(); tile != range.end(); ++tile) {
      for (std::uint32_t p : dirty_[tile]) {
        frame_.pixels()[p] = g.radiance[p];
        classes_[p] = PixelClass::Reused;
      }
      dirty_[tile].clear();
      tile_reach_[tile] = o.all.empty() ? Reach{} : beams_reach(g.tile(tile), o, kReachAll);
    }
  });
  // The tiles to test, each a task of its own: O's work lies in a few of them, which a
  // split of the whole image in ranges would leave to one thread.
  auto in_o_rect = [&](std::size_t tile) {
    const TileRect r = tile_rect(st.width, st.height, tile);
    return o_rect.meets({r.x0, r.y0, r.x1, r.y1});
  };
  tested_.clear();
  for (std::size_t tile = 0; tile < tiles; ++tile)
    if (in_o_rect(tile) || tile_reach_[tile].any()) tested_.push_back(static_cast<std::uint32_t>(tile));

  const Tracer full(scene_, st.depth);
  tbb::enumerable_thread_specific<UpdateStats> local;
  tbb::parallel_for(std::size_t{0}, tested_.size(), [&](std::size_t k) {
    UpdateStats& stats = local.local();
    const std::size_t tile = tested_[k];
    const TileRect r = tile_rect(st.width, st.height, tile);
    const int x0 = r.x0, y0 = r.y0, x1 = r.x1, y1 = r.y1;
    const Reach& reach = tile_reach_[tile];
    ++stats.tiles_tested;

    // Which of each block's stored rays O may meet; none where the tile's cannot.
    BlockReach block_reach[kBlocksPerTile] = {};
    TileBlocks& blocks = blocks_[tile];
    if (reach.any()) {
      if (!blocks.built) build_blocks(scene_, g, rays, tile, blocks);
      const std::span<const Beam> beams = blocks.beams;
      const int per_block = g.beams_per_tile();
      for (int b = 0; b < kBlocksPerTile; ++b)
        for (int deep = 0; deep < 2; ++deep)
          block_reach[b].from[deep] =
              beams_reach(beams.subspan(block_beams(b, deep, per_block), static_cast<std::size_t>(per_block)), o, reach);
    }

    Evaluator ev{scene_, g, *o_set_, full, o, stats, {}};
    const int w = x1 - x0;
    for (int b = 0; b < kBlocksPerTile; ++b) {
      const BlockReach& block = block_reach[b];
      const int bx0 = x0 + b % kBlocksAlong * kBlockSize, by0 = y0 + b / kBlocksAlong * kBlockSize;
      const PixelRect pixels{bx0, by0, std::min(bx0 + kBlockSize, x1), std::min(by0 + kBlockSize, y1)};
      if (pixels.empty() || (!o_rect.meets(pixels) && !block.any())) continue;
      for (int y = pixels.y0; y < pixels.y1; ++y)
        for (int x = pixels.x0; x < pixels.x1; ++x) {
          const std::size_t j = static_cast<std::size_t>(block_order(x - x0, y - y0));
          const bool in_o_rect = o_rect.contains(x, y);
          // Which of the pixel's stored rays O may meet, ray by ray: outside O's rectangle
          // before the primary ray is even built.
          auto pixel_reach = [&] { return block.any() ? stored_reach(blocks, j, block, o) : Reach{}; };
          std::optional<Reach> may;
          if (!in_o_rect && !(may = pixel_reach())->any()) continue;
          const std::size_t p = static_cast<std::size_t>(y) * st.width + x;
          const Ray ray = rays.primary(x, y);
          const float t_r = g.primary_t[p];
          std::optional<Hit> o_hit;
          if (in_o_rect && o.may([&](const Bounds& bb) { return ray_may_hit(ray.org, ray.dir, ray.tnear, t_r, bb); })) {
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
          if (!may) may = pixel_reach();
          if (!may->any()) continue;
          const std::size_t i = static_cast<std::size_t>((y - y0) * w + (x - x0));  // the pixel's place in row order
          const TreeAt at{x, y, p, blocks.first[j], r.first_pixel + i + 1};
          ++stats.tested_pixels;
          const std::optional<glm::vec3> value = ev.pixel(at, ray, o_hit, *may);
          if (!value) continue;
          frame_.pixels()[p] = *value;
          classes_[p] = PixelClass::Updated;
          dirty_[tile].push_back(static_cast<std::uint32_t>(p));
          ++stats.updated_pixels;
        }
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
