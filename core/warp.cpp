#include "core/warp.h"

#include <algorithm>
#include <atomic>
#include <bit>
#include <cmath>
#include <limits>

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include "core/camera.h"
#include "core/culling.h"
#include "core/error.h"

namespace splitray {

namespace {

constexpr std::uint64_t kEmpty = ~std::uint64_t{0};
constexpr float kInf = std::numeric_limits<float>::infinity();

// A positive float's bits order like the float: the z-test is an integer minimum.
std::uint64_t key(float depth, std::uint32_t source) {
  return (static_cast<std::uint64_t>(std::bit_cast<std::uint32_t>(depth)) << 32) | source;
}

void atomic_min(std::uint64_t& z, std::uint64_t v) {
  std::atomic_ref<std::uint64_t> a(z);
  std::uint64_t cur = a.load(std::memory_order_relaxed);
  while (v < cur && !a.compare_exchange_weak(cur, v, std::memory_order_relaxed)) {
  }
}

constexpr std::uint32_t kNoSource = ~std::uint32_t{0};

// Whether a projected sample lands on a w x h screen, in front of the eye. With & rather
// than &&: no branches, so that the loops over a row that test it run in SIMD lanes.
inline bool lands(float sx, float sy, float sz, float w, float h) {
  return (sz > 0.0f) & (sx >= 0.0f) & (sx < w) & (sy >= 0.0f) & (sy < h);
}

// The splat's bands of source rows, and each band's window of target rows: those of a
// band b are [b B - B/2, b B + 3B/2), so that the windows of the bands of one parity are
// apart. A small turn or move lands a band's samples in its window.
constexpr int kSplatBandRows = 32;

// What targets() gives a sample: where it does not land (or is O's), and the bit that it
// lands outside its band's window (then the rest is its target pixel).
constexpr std::uint32_t kNoTarget = ~std::uint32_t{0};
constexpr std::uint32_t kOutsideWindow = std::uint32_t{1} << 31;

// The target pixel that each projected sample of a source row lands in, with
// kOutsideWindow where its row is not in [window_lo, window_hi); kNoTarget where it does
// not land or is O's. Branch-free, so that it runs in SIMD lanes: a sample that does not
// land is converted as 0 (a float out of an int's range may not be).
void targets(const float* __restrict sx, const float* __restrict sy, const float* __restrict sz,
             const PixelClass* __restrict classes, std::size_t n, int w, int h, int window_lo, int window_hi,
             std::uint32_t* __restrict out) {
  const float fw = static_cast<float>(w), fh = static_cast<float>(h);
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint32_t counts = lands(sx[i], sy[i], sz[i], fw, fh) & (classes[i] != PixelClass::Object);
    const std::uint32_t mask = 0u - counts;  // all ones where it counts
    const float x = std::bit_cast<float>(std::bit_cast<std::uint32_t>(sx[i]) & mask);
    const float y = std::bit_cast<float>(std::bit_cast<std::uint32_t>(sy[i]) & mask);
    const int row = static_cast<int>(y);
    const std::uint32_t inside = (row >= window_lo) & (row < window_hi);
    const auto q =
        static_cast<std::uint32_t>(row * w + static_cast<int>(x)) | (kOutsideWindow & (inside - 1u));
    out[i] = (q & mask) | ~mask;
  }
}

struct Basis {
  glm::vec3 right, up, forward;
};

Basis basis_of(const Camera& c) {
  const glm::vec3 f = glm::normalize(c.target - c.eye);
  const glm::vec3 r = glm::normalize(glm::cross(f, c.up));
  return {r, glm::cross(r, f), f};
}

}  // namespace

double CameraDistance::share() const {
  return std::max({turn_deg / kMaxWarpTurnDeg, move / kMaxWarpMove, fov_change_deg / kMaxWarpFovChangeDeg});
}

float scene_size(const Scene& scene) {
  const Bounds b = scene.desc().bounds();
  return b.empty() ? 1.0f : std::max(glm::length(b.extent()), std::numeric_limits<float>::min());
}

CameraDistance camera_distance(const Scene& scene, const Camera& from, const Camera& to) {
  CameraDistance d;
  d.move = glm::length(to.eye - from.eye) / scene_size(scene);
  if (from.screen || to.screen) {
    // An off-axis view's image plane is its screen: the same screen is the same view
    // direction (a tracked head moves only the eye); another one is another lens.
    d.fov_change_deg = from.screen == to.screen ? 0.0 : kInf;
    return d;
  }
  const Basis a = basis_of(from), b = basis_of(to);
  // The rotation from one basis to the other turns by acos((trace - 1) / 2).
  const double trace = glm::dot(a.right, b.right) + glm::dot(a.up, b.up) + glm::dot(a.forward, b.forward);
  d.turn_deg = glm::degrees(std::acos(std::clamp((trace - 1.0) / 2.0, -1.0, 1.0)));
  d.fov_change_deg = std::abs(static_cast<double>(to.fov_deg) - static_cast<double>(from.fov_deg));
  return d;
}

const char* warp_refusal(const CameraDistance& d) {
  if (d.fov_change_deg > kMaxWarpFovChangeDeg) return "field of view changed";
  if (d.turn_deg > kMaxWarpTurnDeg) return "camera turned too far";
  if (d.move > kMaxWarpMove) return "camera moved too far";
  return nullptr;
}

bool view_dependent(const Material& m) {
  auto weight = [](const glm::vec3& c) { return std::max({c.x, c.y, c.z}); };
  return weight(m.specular) >= kReshadeMinWeight || has_weight(m.reflectance) || has_weight(m.transmission) ||
         m.clearcoat > 0.0f || (m.pbr && m.metal_rough_texture.present());
}

Warper::Warper(const Scene& scene, int depth, std::size_t budget, WarpOptions options)
    : scene_(scene), full_(scene, depth), budget_(budget), options_(options) {
  // With a headlight, diffuse shading moves with the eye too: every surface is re-shaded.
  bool headlight = false;
  for (const Light& l : scene.lights()) headlight = headlight || l.follows_eye;
  for (std::size_t m = 0; m < scene.desc().materials.size(); ++m)
    material_view_dependent_.push_back(headlight || view_dependent(scene.material(static_cast<MaterialId>(m))));
  for (ObjectId id = 0; id < scene.object_count(); ++id) {
    bool any = false;
    for (MaterialId m : scene.object(id).mesh.materials) any = any || material_view_dependent_[m];
    object_view_dependent_.push_back(any);
  }
}

WarpStats Warper::warp(const GBuffer& g, const Image& source, std::span<const PixelClass> classes,
                       const InstanceSet& o, const Camera& camera, Image& out) {
  const int w = g.width(), h = g.height();
  const std::size_t n = g.pixels();
  if (source.width() != w || source.height() != h) throw Error("warp: the source frame is not the G-buffer's size");
  if (!classes.empty() && classes.size() != n) throw Error("warp: pixel classes of another size");
  if (out.width() != w || out.height() != h) out = Image(w, h);
  if (zbuffer_.size() != n) {
    // Empty from here on: each warp empties it again as it finishes (the fill pass).
    zbuffer_.assign(n, kEmpty);
  }
  const CameraRays from(g.state.camera, w, h), to(camera, w, h);
  // Rays that left the scene are splatted as points very far along them.
  const float far = 1e4f * std::max(1.0f, scene_size(scene_));
  WarpStats total;
  total.distance = camera_distance(scene_, g.state.camera, camera);
  if (options_.refuse && (total.refused = warp_refusal(total.distance))) return total;

  const ViewState& was = positions_state_;
  if (positions_of_ != &g || !(was.camera == g.state.camera) || was.selection != g.state.selection ||
      was.transforms != g.state.transforms || was.depth != g.state.depth || positions_.x.size() != n) {
    positions_.x.resize(n);
    positions_.y.resize(n);
    positions_.z.resize(n);
    objects_.resize(n);
    visible_.resize(n);
    shadow_uniform_.resize(n);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, g.tiles()), [&](const tbb::blocked_range<std::size_t>& r) {
      for (std::size_t t = r.begin(); t != r.end(); ++t)
        g.for_each_tree(t, [&](const TreeAt& at) {
          objects_[at.pixel] = g.object[at.first];
          visible_[at.pixel] = g.visible[at.first];
        });
    });
    tbb::parallel_for(tbb::blocked_range<int>(0, h, 8), [&](const tbb::blocked_range<int>& rows) {
      for (int y = rows.begin(); y != rows.end(); ++y)
        for (int x = 0; x < w; ++x) {
          const std::size_t p = static_cast<std::size_t>(y) * w + x;
          const Ray ray = from.primary(x, y);
          const glm::vec3 at = ray.org + (std::isfinite(g.primary_t[p]) ? g.primary_t[p] : far) * ray.dir;
          positions_.x[p] = at.x;
          positions_.y[p] = at.y;
          positions_.z[p] = at.z;
          // Away from R's shadow edges (the 8 neighbours on the same object, lit by the
          // same lights) a point nearby has the source's R-shadows.
          bool uniform = true;
          for (int dy = -1; dy <= 1; ++dy)
            for (int dx = -1; dx <= 1; ++dx) {
              const int nx = std::clamp(x + dx, 0, w - 1), ny = std::clamp(y + dy, 0, h - 1);
              const std::size_t a = static_cast<std::size_t>(ny) * w + nx;
              uniform = uniform && objects_[a] == objects_[p] && visible_[a] == visible_[p];
            }
          shadow_uniform_[p] = uniform;
        }
    });
    positions_of_ = &g;
    positions_state_ = g.state;
  }

  // 1. Forward splat with a z-test, each source pixel to the target pixel it lands in: a
  // row projected at a time (in SIMD lanes), then its samples z-tested one by one. An
  // atomic minimum would cost most of the splat: instead the bands of source rows of one
  // parity are splatted side by side, each with plain loads and stores into its window of
  // target rows, which no other band of that parity reaches; then the other parity's.
  // Samples that land outside their band's window (a larger turn or move) are kept and
  // z-tested last, with atomic minima. The minimum, and so the frame, is the same.
  const int bands = (h + kSplatBandRows - 1) / kSplatBandRows;
  no_classes_.resize(w);  // a row of no pixel of O, where the frame has no classes
  for (auto& outside : outside_window_) outside.clear();
  auto splat_band = [&](int b) {
    std::vector<float> projected(3 * static_cast<std::size_t>(w));
    std::vector<std::uint32_t> target(w);
    std::vector<Sample>& outside = outside_window_.local();
    const float *sx = projected.data(), *sy = sx + w, *sz = sy + w;
    const int window_lo = b * kSplatBandRows - kSplatBandRows / 2, window_hi = window_lo + 2 * kSplatBandRows;
    for (int y = b * kSplatBandRows; y < std::min(h, (b + 1) * kSplatBandRows); ++y) {
      const std::size_t row = static_cast<std::size_t>(y) * w;
      auto of_row = [&](const std::vector<float>& v) { return std::span<const float>(v.data() + row, w); };
      const std::span<float> all(projected);
      to.project(of_row(positions_.x), of_row(positions_.y), of_row(positions_.z), all.first(w),
                 all.subspan(w, w), all.last(w));
      targets(sx, sy, sz, classes.empty() ? no_classes_.data() : classes.data() + row, w, w, h, window_lo,
              window_hi, target.data());
      for (int x = 0; x < w; ++x) {
        const std::uint32_t t = target[x];
        if (t == kNoTarget) continue;
        const std::uint64_t k = key(sz[x], static_cast<std::uint32_t>(row + x));
        if (t & kOutsideWindow)
          outside.push_back({k, t & ~kOutsideWindow});
        else
          zbuffer_[t] = std::min(zbuffer_[t], k);  // this band alone writes this row now
      }
    }
  };
  for (int parity = 0; parity < 2; ++parity)
    tbb::parallel_for(0, (bands - parity + 1) / 2, [&](int i) { splat_band(parity + 2 * i); });
  for (const std::vector<Sample>& outside : outside_window_)
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, outside.size(), 4096), [&](const auto& r) {
      for (std::size_t i = r.begin(); i != r.end(); ++i)
        atomic_min(zbuffer_[outside[i].target], outside[i].key);
    });

  // 2. Resolve, and fill cracks: an empty pixel between two samples of one surface
  // (left and right, or above and below, at depths within 5%) takes their mean.
  auto depth_of = [&](std::size_t q) { return std::bit_cast<float>(static_cast<std::uint32_t>(zbuffer_[q] >> 32)); };
  auto filled = [&](int x, int y) {
    return x >= 0 && y >= 0 && x < w && y < h && zbuffer_[static_cast<std::size_t>(y) * w + x] != kEmpty;
  };
  tbb::enumerable_thread_specific<WarpStats> local;
  hole_.resize(n);
  source_of_.resize(n);
  row_holes_.resize(h);
  std::vector<std::uint8_t>& hole = hole_;
  // Only a re-shade reads which source pixel a target pixel shows.
  const bool keep_sources = options_.reshade;
  tbb::parallel_for(tbb::blocked_range<int>(0, h, 8), [&](const tbb::blocked_range<int>& rows) {
    WarpStats& st = local.local();
    // In locals: the stores of bytes (hole) could otherwise alias anything and reload them.
    const std::uint64_t* const z = zbuffer_.data();
    std::uint8_t* const holes = hole.data();
    std::uint32_t* const sources = source_of_.data();
    glm::vec3* const pixels = out.pixels().data();
    const glm::vec3* const from_pixels = source.pixels().data();
    std::uint64_t warped = 0;
    for (int y = rows.begin(); y != rows.end(); ++y) {
      std::vector<std::uint32_t>& row_holes = row_holes_[y];
      row_holes.clear();
      for (int x = 0; x < w; ++x) {
        const std::size_t q = static_cast<std::size_t>(y) * w + x;
        const std::uint64_t k = z[q];
        holes[q] = 0;
        if (k != kEmpty) {
          if (keep_sources) sources[q] = static_cast<std::uint32_t>(k);
          pixels[q] = from_pixels[static_cast<std::uint32_t>(k)];
          ++warped;
          continue;
        }
        if (keep_sources) sources[q] = kNoSource;
        // A crack: at least three of the eight neighbours are covered, and the front-most
        // of them lie on one surface (within 5% in depth): the mean of those fills it.
        // Where neighbours differ in depth (a disocclusion) it stays a hole.
        float front = kInf;
        int covered = 0;
        std::uint32_t front_source = kNoSource;  // what a re-shade takes the crack's surface from
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx)
            if ((dx || dy) && filled(x + dx, y + dy)) {
              ++covered;
              const std::size_t a = static_cast<std::size_t>(y + dy) * w + (x + dx);
              if (depth_of(a) < front) {
                front = depth_of(a);
                front_source = static_cast<std::uint32_t>(zbuffer_[a]);
              }
            }
        bool crack = false;
        if (covered >= 3) {
          glm::vec3 sum{0.0f};
          int count = 0;
          for (int dy = -1; dy <= 1; ++dy)
            for (int dx = -1; dx <= 1; ++dx) {
              if (!(dx || dy) || !filled(x + dx, y + dy)) continue;
              const std::size_t a = static_cast<std::size_t>(y + dy) * w + (x + dx);
              if (depth_of(a) > front * 1.05f) continue;
              sum += source.pixels()[zbuffer_[a] & 0xFFFFFFFFu];
              ++count;
            }
          crack = count >= 2 && count * 2 >= covered;
          if (crack) out.pixels()[q] = sum / static_cast<float>(count);
        }
        if (crack) {
          ++st.cracks;
          if (keep_sources) sources[q] = front_source;
        } else {
          holes[q] = 1;
          row_holes.push_back(static_cast<std::uint32_t>(q));
        }
      }
    }
    st.warped += warped;
  });

  // 3. O at the current camera, composited by depth against the warped samples; where O
  // is in front, a hole is no hole.
  Bounds o_box;
  for (ObjectId id : o.members()) o_box.add(scene_.world_bounds(id));
  o_box = expanded(o_box, kCullEpsilons * scene_.epsilon());
  if (!o_box.empty()) {
    // O's rectangle on the new screen; all of it if O reaches behind the eye.
    const PixelRect r = screen_rect(to, o_box);
    tbb::parallel_for(tbb::blocked_range<int>(r.y0, std::max(r.y0, r.y1), 4), [&](const tbb::blocked_range<int>& rows) {
      WarpStats& st = local.local();
      for (int y = rows.begin(); y != rows.end(); ++y)
        for (int x = r.x0; x < r.x1; ++x) {
          const std::size_t q = static_cast<std::size_t>(y) * w + x;
          const Ray ray = to.primary(x, y);
          if (!ray_may_hit(ray.org, ray.dir, ray.tnear, kInf, o_box)) continue;
          ++st.rays.primary;
          const std::optional<Hit> hit = intersect(o.handle(), ray);
          if (!hit) continue;
          // The warped sample's distance along this ray (its view depth over the cosine).
          const std::uint64_t k = zbuffer_[q];
          const float behind = k == kEmpty ? kInf : depth_of(q) / glm::dot(ray.dir, to.forward());
          if (hit->t >= behind) continue;
          out.pixels()[q] = full_.shade(ray, hit, 0, st.rays);
          hole[q] = 3;  // O's
          ++st.o_pixels;
        }
    });
  }
  // The holes in order, less those O covers.
  holes_.clear();
  for (const std::vector<std::uint32_t>& row : row_holes_)
    for (std::uint32_t q : row)
      if (hole[q] == 1) holes_.push_back(q);
  // Holes are traced at the full resolution where the budget covers them; else at the
  // finest reduced one that it covers (one ray for each block of scale x scale pixels
  // with holes, its colour for the block's holes), else at the coarsest, spread.
  int scale = 1;
  for (int s : kHoleScales) {
    if (s > 1 && !options_.coarse_holes) break;
    scale = s;
    if (s == 1) {
      reps_ = holes_;  // each hole its own block: no block map to fill
    } else {
      const int bw = (w + s - 1) / s;
      block_rep_.assign(static_cast<std::size_t>(bw) * ((h + s - 1) / s), kNoSource);
      reps_.clear();
      for (std::uint32_t q : holes_) {
        std::uint32_t& rep = block_rep_[static_cast<std::size_t>(q / w / s) * bw + (q % w) / s];
        if (rep == kNoSource) {
          rep = q;
          reps_.push_back(q);
        }
      }
    }
    if (reps_.size() <= budget_) break;
  }
  const std::size_t traced = std::min(reps_.size(), budget_);
  // A frame that would be more than a little fill is not warped: fill is for cracks, not
  // for disocclusions.
  const double fill = reps_.empty() ? 0.0
                                    : static_cast<double>(holes_.size()) * static_cast<double>(reps_.size() - traced) /
                                          static_cast<double>(reps_.size());
  if (options_.refuse && fill > kMaxWarpFillFraction * static_cast<double>(n)) {
    total.refused = "holes beyond the budget";
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 4096), [&](const auto& r) {
      for (std::size_t q = r.begin(); q != r.end(); ++q) zbuffer_[q] = kEmpty;
    });
    return total;
  }
  // 4. Re-shade: a warped pixel keeps the source's primary visibility (its object), but
  // where that object's shading depends on the view, the current camera's ray is re-hit
  // against the object alone (the split path's solo query: exact where the object is
  // right) and shaded anew, its highlights, reflections and refractions traced. Where
  // the ray misses the object (its silhouette moved), the pixel is traced fully.
  if (options_.reshade) {
    const bool sky = scene_.desc().sky.has_value();
    tbb::parallel_for(tbb::blocked_range<int>(0, h, 4), [&](const tbb::blocked_range<int>& rows) {
      WarpStats& st = local.local();
      for (int y = rows.begin(); y != rows.end(); ++y)
        for (int x = 0; x < w; ++x) {
          const std::size_t q = static_cast<std::size_t>(y) * w + x;
          if (hole[q] != 0 || source_of_[q] == kNoSource) continue;
          const std::uint16_t obj = objects_[source_of_[q]];
          if (obj == GBuffer::kMiss) {
            if (sky) out.pixels()[q] = background_radiance(scene_.desc(), to.primary(x, y).dir);
            continue;
          }
          if (!object_view_dependent_[obj]) continue;
          const Ray ray = to.primary(x, y);
          ++st.rays.primary;
          const std::optional<Hit> hit = intersect(scene_.solo(obj).handle(), ray);
          if (!hit) {
            ++st.rays.primary;
            out.pixels()[q] = full_.trace(ray, 0, st.rays);
            ++st.rehit_missed;
            ++st.reshaded;
            continue;
          }
          if (!material_view_dependent_[scene_.object(obj).mesh.materials[hit->prim]]) continue;
          // R's shadows are the source point's where the re-hit is that point, give or
          // take the warp's resampling, and no shadow edge is near it; elsewhere traced.
          const glm::vec3 at = ray.org + hit->t * ray.dir;
          const std::uint32_t sp = source_of_[q];
          const glm::vec3 source_at(positions_.x[sp], positions_.y[sp], positions_.z[sp]);
          const bool near = shadow_uniform_[sp] &&
                            glm::length(at - source_at) <= kReuseShadowPixels * ray.cone_spread * hit->t;
          out.pixels()[q] =
              reshade(ray, *hit, near ? std::optional<LightMask>(visible_[sp]) : std::nullopt, o, o_box, st.rays);
          st.shadows_traced += !near;
          ++st.reshaded;
        }
    });
  }
  // 5. Holes (or their blocks' representatives), traced exactly up to the budget, spread
  // evenly over them; a block's other holes take its colour; the rest are filled from the
  // nearest covered pixel of their row.
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, traced, 64), [&](const auto& r) {
    WarpStats& st = local.local();
    for (std::size_t i = r.begin(); i != r.end(); ++i) {
      const std::size_t q = reps_[traced == reps_.size() ? i : i * reps_.size() / traced];
      const int x = static_cast<int>(q % w), y = static_cast<int>(q / w);
      ++st.rays.primary;
      out.pixels()[q] = full_.trace(to.primary(x, y), 0, st.rays);
      hole[q] = 2;  // exact
    }
  });
  total.holes = holes_.size();
  total.retraced = traced;
  total.hole_scale = scale;
  if (scale > 1) {
    const int bw = (w + scale - 1) / scale;
    for (std::uint32_t q : holes_) {
      const std::uint32_t rep = block_rep_[static_cast<std::size_t>(q / w / scale) * bw + (q % w) / scale];
      if (hole[q] != 1 || hole[rep] != 2) continue;
      out.pixels()[q] = out.pixels()[rep];
      hole[q] = 4;  // at the reduced resolution
      ++total.upsampled;
    }
  }
  // Rows are independent: filled side by side; the z-buffer is emptied for the next warp
  // on the way (nothing reads it any more).
  std::atomic<std::uint64_t> filled_count{0};
  tbb::parallel_for(tbb::blocked_range<int>(0, h, 8), [&](const tbb::blocked_range<int>& rows) {
    std::uint64_t count = 0;
    for (int y = rows.begin(); y != rows.end(); ++y) {
      const std::size_t row = static_cast<std::size_t>(y) * w;
      for (int x = 0; x < w; ++x) zbuffer_[row + x] = kEmpty;
      int last = -1;
      for (int x = 0; x < w; ++x) {
        if (hole[row + x] != 1) {
          last = x;
          continue;
        }
        int next = x;
        while (next < w && hole[row + next] == 1) ++next;
        const int from_x = last >= 0 ? last : (next < w ? next : -1);
        for (int f = x; f < next; ++f) {
          out.pixels()[row + f] = from_x >= 0 ? out.pixels()[row + from_x] : scene_.desc().background;
          ++count;
        }
        x = next - 1;
      }
    }
    filled_count += count;
  });
  total.filled = filled_count.load();

  for (const WarpStats& s : local) {
    total.warped += s.warped;
    total.cracks += s.cracks;
    total.o_pixels += s.o_pixels;
    total.reshaded += s.reshaded;
    total.rehit_missed += s.rehit_missed;
    total.shadows_traced += s.shadows_traced;
    total.rays += s.rays;
  }
  return total;
}

glm::vec3 Warper::reshade(const Ray& ray, const Hit& hit, std::optional<LightMask> r_visible, const InstanceSet& o,
                          const Bounds& o_box, RayCounts& counts) const {
  const SurfaceHit sh = surface_hit(scene_, ray, hit);
  const LocalShading s = shade_local(scene_, sh, ray.dir);
  if (!r_visible) {
    const LightMask visible = full_.visible_lights(sh, s.lit, counts);
    const auto [reflected, refracted] = children(s, counts);
    return combine(s, visible, reflected, refracted);
  }
  LightMask visible = *r_visible & s.lit;
  const LightMask testable = visible & scene_.shadowed_lights();  // O cannot block the others
  for (int l = 0; testable >> l; ++l) {
    if (!((testable >> l) & 1u)) continue;
    const Ray shadow = shadow_ray(scene_, sh, l);
    if (!ray_may_hit(shadow.org, shadow.dir, shadow.tnear, shadow.tfar, o_box)) continue;
    ++counts.shadow;
    if (occluded(o.handle(), shadow)) visible &= ~(LightMask{1} << l);
  }
  const auto [reflected, refracted] = children(s, counts);
  return combine(s, visible, reflected, refracted);
}

std::pair<glm::vec3, glm::vec3> Warper::children(const LocalShading& s, RayCounts& counts) const {
  const std::uint8_t spawned = full_.children(s, 0);
  std::pair<glm::vec3, glm::vec3> out{glm::vec3(0.0f), glm::vec3(0.0f)};
  if (spawned & kReflectedChild) {
    ++counts.reflected;
    out.first = full_.trace(s.reflected, 1, counts);
  }
  if (spawned & kRefractedChild) {
    ++counts.refracted;
    out.second = full_.trace(s.refracted, 1, counts);
  }
  return out;
}

double psnr(const Image& image, const Image& reference) {
  if (image.width() != reference.width() || image.height() != reference.height())
    throw Error("psnr: images of different sizes");
  const Image8 a = to_srgb8(image), b = to_srgb8(reference);
  double se = 0.0;
  for (std::size_t i = 0; i < a.rgb.size(); ++i) {
    const double d = (static_cast<double>(a.rgb[i]) - static_cast<double>(b.rgb[i])) / 255.0;
    se += d * d;
  }
  if (se == 0.0) return std::numeric_limits<double>::infinity();
  return 10.0 * std::log10(static_cast<double>(a.rgb.size()) / se);
}

}  // namespace splitray
