#include "core/warp.h"

#include <algorithm>
#include <atomic>
#include <bit>
#include <chrono>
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

}  // namespace

double CameraDistance::share() const {
  return std::max({turn_deg / kMaxWarpTurnDeg, move / kMaxWarpMove, fov_change_deg / kMaxWarpFovChangeDeg});
}

float scene_size(const Scene& scene) {
  const Bounds b = scene.desc().model_bounds();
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
  const CameraAxes a = camera_axes(from), b = camera_axes(to);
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
    // With a headlight every colour moves with the eye: as a mirror's would.
    float highlight = 0.0f, mirror = headlight ? 1.0f : 0.0f;
    auto most = [](const glm::vec3& c) { return std::max({c.x, c.y, c.z}); };
    for (MaterialId m : scene.object(id).mesh.materials) {
      any = any || material_view_dependent_[m];
      const Material& mat = scene.material(m);
      if (most(mat.specular) >= kReshadeMinWeight)
        highlight = std::max(highlight, most(mat.specular) * std::sqrt(std::max(mat.shininess, 1.0f)));
      // A clear coat reflects by Fresnel: 4% head on, all at grazing angles.
      mirror = std::max({mirror, most(mat.reflectance), most(mat.transmission), 0.25f * mat.clearcoat});
      // A texture may give any of these: counted as a full mirror and a common highlight.
      if (mat.pbr && mat.metal_rough_texture.present()) {
        highlight = std::max(highlight, 8.0f);
        mirror = 1.0f;
      }
    }
    object_view_dependent_.push_back(any);
    object_highlight_.push_back(highlight);
    object_mirror_.push_back(std::min(mirror, 1.0f));
  }
}

// What one warp() call works on: the cameras, the frame, and per-thread counts.
struct Warper::Pass {
  const GBuffer& g;
  const Image& source;
  std::span<const PixelClass> classes;
  const InstanceSet& o;
  const Camera& camera;
  Image& out;
  int w, h;       // the target's size (the current camera's image)
  std::size_t n;
  int sw, sh;     // the source's (the G-buffer's)
  CameraRays from, to;
  float pixel_angle;  // a pixel's angle at the image's centre, radians
  float eye_depth;    // the new eye's depth in the source's view
  Bounds o_box;
  tbb::enumerable_thread_specific<WarpStats> local;
};

namespace {

double ms_between(std::chrono::steady_clock::time_point a, std::chrono::steady_clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

// The display value that the re-shade's prediction compares colours in: a gamma of 2,
// near enough sRGB's for a ranking and cheap.
inline float display(float linear) { return std::sqrt(std::clamp(linear, 0.0f, 1.0f)); }

}  // namespace

void Warper::prepare_source(const GBuffer& g, const Image& source, WarpStats& st) {
  const int w = g.width(), h = g.height();
  const std::size_t n = g.pixels();
  const ViewState& was = positions_state_;
  const bool same = positions_of_ == &g && was.camera == g.state.camera && was.selection == g.state.selection &&
                    was.transforms == g.state.transforms && was.depth == g.state.depth && positions_.x.size() == n;
  if (same && contrast_of_ == &source) return;
  const auto t0 = std::chrono::steady_clock::now();
  const CameraRays from(g.state.camera, w, h);
  // Rays that left the scene are splatted as points very far along them.
  const float far = 1e4f * std::max(1.0f, scene_size(scene_));
  if (!same) {
    positions_.x.resize(n);
    positions_.y.resize(n);
    positions_.z.resize(n);
    objects_.resize(n);
    visible_.resize(n);
    parallax_.resize(n);
    depth_.resize(n);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, g.tiles()), [&](const tbb::blocked_range<std::size_t>& r) {
      for (std::size_t t = r.begin(); t != r.end(); ++t)
        g.for_each_tree(t, [&](const TreeAt& at) {
          objects_[at.pixel] = g.object[at.first];
          visible_[at.pixel] = g.visible[at.first];
          // How far the first segments after the primary reach, against the primary's
          // distance: what share of a turn of the view direction they carry on screen.
          float parallax = 0.0f;
          const std::uint8_t mask = g.children[at.first];
          const float d = g.primary_t[at.pixel];
          std::size_t child = at.first + 1;
          for (int c = 0; c < child_count(mask); ++c) {
            const float s = decode_half(g.t_half[child - at.shift]);
            parallax = std::max(parallax, std::isfinite(s) ? s / (d + s) : 1.0f);
            if (c + 1 < child_count(mask)) child = g.subtree_end(child);
          }
          parallax_[at.pixel] = parallax;
        });
    });
    // Each pixel's point, and its depth in the source's view; then the edges (a
    // 4-neighbour on another object, or away in depth).
    edge_.resize(n);
    const glm::vec3 eye = g.state.camera.eye, forward = from.forward();
    tbb::parallel_for(tbb::blocked_range<int>(0, h, 8), [&](const tbb::blocked_range<int>& rows) {
      for (int y = rows.begin(); y != rows.end(); ++y) {
        float* const xs = positions_.x.data() + static_cast<std::size_t>(y) * w;
        float* const ys = positions_.y.data() + static_cast<std::size_t>(y) * w;
        float* const zs = positions_.z.data() + static_cast<std::size_t>(y) * w;
        float* const depths = depth_.data() + static_cast<std::size_t>(y) * w;
        const float* const ts = g.primary_t.data() + static_cast<std::size_t>(y) * w;
        for (int x = 0; x < w; ++x) {
          const glm::vec3 dir = glm::normalize(from.through(static_cast<float>(x) + 0.5f, static_cast<float>(y) + 0.5f));
          const float t = std::isfinite(ts[x]) ? ts[x] : far;
          xs[x] = eye.x + t * dir.x;
          ys[x] = eye.y + t * dir.y;
          zs[x] = eye.z + t * dir.z;
          depths[x] = t * glm::dot(dir, forward);
        }
      }
    });
    tbb::parallel_for(tbb::blocked_range<int>(0, h, 8), [&](const tbb::blocked_range<int>& rows) {
      const std::uint16_t* const obj = objects_.data();
      const float* const depth = depth_.data();
      std::uint8_t* const edges = edge_.data();
      for (int y = rows.begin(); y != rows.end(); ++y) {
        const std::size_t row = static_cast<std::size_t>(y) * w;
        const std::size_t up = y > 0 ? row - w : row, down = y + 1 < h ? row + w : row;
        auto differs = [&](std::size_t a, std::size_t b) {
          return (obj[a] != obj[b]) | !(std::abs(depth[a] - depth[b]) <= kSameSurfaceDepth * depth[b]);
        };
        for (int x = 0; x < w; ++x) {
          const std::size_t p = row + x;
          const std::size_t left = x > 0 ? p - 1 : p, right = x + 1 < w ? p + 1 : p;
          edges[p] = differs(left, p) | differs(right, p) | differs(up + x, p) | differs(down + x, p);
        }
      }
    });
    positions_of_ = &g;
    positions_state_ = g.state;
  }
  // The ranges of the source's colours over blocks of 2, 4, .. 64 pixels: each level of
  // the next finer one's.
  for (int k = 1; k <= kRangeLevels; ++k) {
    const int bw = (w + (1 << k) - 1) >> k, bh = (h + (1 << k) - 1) >> k;
    const int fw = (w + (1 << (k - 1)) - 1) >> (k - 1), fh = (h + (1 << (k - 1)) - 1) >> (k - 1);
    ranges_[k].resize(static_cast<std::size_t>(bw) * bh);
    tbb::parallel_for(tbb::blocked_range<int>(0, bh, 4), [&](const tbb::blocked_range<int>& rows) {
      const glm::vec3* px = source.pixels().data();
      for (int by = rows.begin(); by != rows.end(); ++by)
        for (int bx = 0; bx < bw; ++bx) {
          Range r{{255, 255, 255}, {0, 0, 0}};
          glm::vec3 lo(std::numeric_limits<float>::infinity()), hi(-std::numeric_limits<float>::infinity());
          for (int dy = 0; dy < 2; ++dy)
            for (int dx = 0; dx < 2; ++dx) {
              const int fx = std::min(2 * bx + dx, fw - 1), fy = std::min(2 * by + dy, fh - 1);
              if (k == 1) {
                // Display values are monotonic in linear ones: the block's extremes are
                // converted once, below.
                const glm::vec3& c = px[static_cast<std::size_t>(fy) * w + fx];
                lo = glm::min(lo, c);
                hi = glm::max(hi, c);
              } else {
                const Range& f = ranges_[k - 1][static_cast<std::size_t>(fy) * fw + fx];
                for (int ch = 0; ch < 3; ++ch) {
                  r.lo[ch] = std::min(r.lo[ch], f.lo[ch]);
                  r.hi[ch] = std::max(r.hi[ch], f.hi[ch]);
                }
              }
            }
          if (k == 1)
            for (int ch = 0; ch < 3; ++ch) {
              r.lo[ch] = static_cast<std::uint8_t>(display(lo[ch]) * 255.0f + 0.5f);
              r.hi[ch] = static_cast<std::uint8_t>(display(hi[ch]) * 255.0f + 0.5f);
            }
          ranges_[k][static_cast<std::size_t>(by) * bw + bx] = r;
        }
    });
  }
  // Each block's range with its neighbours'.
  for (int k = 1; k <= kRangeLevels; ++k) {
    const int bw = (w + (1 << k) - 1) >> k, bh = (h + (1 << k) - 1) >> k;
    halo_[k].resize(ranges_[k].size());
    tbb::parallel_for(tbb::blocked_range<int>(0, bh, 8), [&](const tbb::blocked_range<int>& rows) {
      for (int by = rows.begin(); by != rows.end(); ++by)
        for (int bx = 0; bx < bw; ++bx) {
          std::uint8_t lo[3] = {255, 255, 255}, hi[3] = {0, 0, 0};
          for (int ny = std::max(by - 1, 0); ny <= std::min(by + 1, bh - 1); ++ny)
            for (int nx = std::max(bx - 1, 0); nx <= std::min(bx + 1, bw - 1); ++nx) {
              const Range& r = ranges_[k][static_cast<std::size_t>(ny) * bw + nx];
              for (int c = 0; c < 3; ++c) {
                lo[c] = std::min(lo[c], r.lo[c]);
                hi[c] = std::max(hi[c], r.hi[c]);
              }
            }
          int most = 0;
          for (int c = 0; c < 3; ++c) most = std::max(most, hi[c] - lo[c]);
          halo_[k][static_cast<std::size_t>(by) * bw + bx] = static_cast<std::uint8_t>(most);
        }
    });
  }
  contrast_of_ = &source;
  st.prepare_ms = ms_between(t0, std::chrono::steady_clock::now());
}

void Warper::splat(Pass& p) {
  // Forward splat with a z-test, each source pixel to the target pixel it lands in: a
  // row projected at a time (in SIMD lanes), then its samples z-tested one by one. An
  // atomic minimum would cost most of the splat: instead the bands of source rows of one
  // parity are splatted side by side, each with plain loads and stores into its window of
  // target rows, which no other band of that parity reaches; then the other parity's.
  // Samples that land outside their band's window (a larger turn or move) are kept and
  // z-tested last, with atomic minima. The minimum, and so the frame, is the same.
  // The bands are of source rows, their windows of the target rows they map to (the
  // target may be smaller: a navigation scale).
  const int w = p.sw, h = p.sh;
  const int bands = (h + kSplatBandRows - 1) / kSplatBandRows;
  auto target_row = [&](int source_row) {
    return static_cast<int>(std::floor(static_cast<double>(source_row) * p.h / static_cast<double>(h)));
  };
  // A source k times the target's size (a view's G-buffer warped at a navigation scale)
  // is splatted one sample a k x k block: as many samples as the target has pixels.
  const int stride = std::max(1, std::min(w / std::max(p.w, 1), h / std::max(p.h, 1)));
  no_classes_.resize(w);  // a row of no pixel of O, where the frame has no classes
  for (auto& outside : outside_window_) outside.clear();
  auto splat_band = [&](int b) {
    std::vector<float> projected(3 * static_cast<std::size_t>(w));
    std::vector<std::uint32_t> target(w);
    std::vector<Sample>& outside = outside_window_.local();
    const float *sx = projected.data(), *sy = sx + w, *sz = sy + w;
    const int window_lo = target_row(b * kSplatBandRows - kSplatBandRows / 2),
              window_hi = target_row(b * kSplatBandRows + 3 * kSplatBandRows / 2);
    for (int y = b * kSplatBandRows; y < std::min(h, (b + 1) * kSplatBandRows); y += stride) {
      const std::size_t row = static_cast<std::size_t>(y) * w;
      auto of_row = [&](const std::vector<float>& v) { return std::span<const float>(v.data() + row, w); };
      const std::span<float> all(projected);
      p.to.project(of_row(positions_.x), of_row(positions_.y), of_row(positions_.z), all.first(w),
                   all.subspan(w, w), all.last(w));
      targets(sx, sy, sz, p.classes.empty() ? no_classes_.data() : p.classes.data() + row, w, p.w, p.h, window_lo,
              window_hi, target.data());
      for (int x = 0; x < w; x += stride) {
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
}

void Warper::resolve(Pass& p) {
  // Resolve, and fill cracks: an empty pixel between two samples of one surface
  // (left and right, or above and below, at depths within 5%) takes their mean.
  const int w = p.w, h = p.h;
  auto depth_of = [&](std::size_t q) { return std::bit_cast<float>(static_cast<std::uint32_t>(zbuffer_[q] >> 32)); };
  auto filled = [&](int x, int y) {
    return x >= 0 && y >= 0 && x < w && y < h && zbuffer_[static_cast<std::size_t>(y) * w + x] != kEmpty;
  };
  target_.resize(p.n);
  source_of_.resize(p.n);
  row_holes_.resize(h);
  // Only a re-shade reads which source pixel a target pixel shows.
  const bool keep_sources = options_.reshade;
  const bool resample = options_.resample;
  tbb::parallel_for(tbb::blocked_range<int>(0, h, 8), [&](const tbb::blocked_range<int>& rows) {
    WarpStats& st = p.local.local();
    // In locals: the stores of bytes (target_) could otherwise alias anything and reload them.
    const std::uint64_t* const z = zbuffer_.data();
    Target* const kinds = target_.data();
    std::uint32_t* const sources = source_of_.data();
    glm::vec3* const pixels = p.out.pixels().data();
    const glm::vec3* const from_pixels = p.source.pixels().data();
    std::uint64_t warped = 0;
    for (int y = rows.begin(); y != rows.end(); ++y) {
      std::vector<std::uint32_t>& row_holes = row_holes_[y];
      row_holes.clear();
      for (int x = 0; x < w; ++x) {
        const std::size_t q = static_cast<std::size_t>(y) * w + x;
        const std::uint64_t k = z[q];
        kinds[q] = Target::Warped;
        if (k != kEmpty) {
          const auto sp = static_cast<std::uint32_t>(k);
          if (keep_sources) sources[q] = sp;
          pixels[q] = resample ? resampled(p, x, y, sp) : from_pixels[sp];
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
              sum += from_pixels[zbuffer_[a] & 0xFFFFFFFFu];
              ++count;
            }
          crack = count >= 2 && count * 2 >= covered;
          if (crack) pixels[q] = sum / static_cast<float>(count);
        }
        if (crack) {
          ++st.cracks;
          if (keep_sources) sources[q] = front_source;
        } else {
          kinds[q] = Target::Hole;
          row_holes.push_back(static_cast<std::uint32_t>(q));
        }
      }
    }
    st.warped += warped;
  });
}

void Warper::trace_o(Pass& p) {
  // O at the current camera, composited by depth against the warped samples; where O is
  // in front, a hole is no hole.
  if (p.o_box.empty()) return;
  const int w = p.w;
  auto depth_of = [&](std::size_t q) { return std::bit_cast<float>(static_cast<std::uint32_t>(zbuffer_[q] >> 32)); };
  // O's rectangle on the new screen; all of it if O reaches behind the eye.
  const PixelRect r = screen_rect(p.to, p.o_box);
  tbb::parallel_for(tbb::blocked_range<int>(r.y0, std::max(r.y0, r.y1), 4), [&](const tbb::blocked_range<int>& rows) {
    WarpStats& st = p.local.local();
    for (int y = rows.begin(); y != rows.end(); ++y)
      for (int x = r.x0; x < r.x1; ++x) {
        const std::size_t q = static_cast<std::size_t>(y) * w + x;
        const Ray ray = p.to.primary(x, y);
        if (!ray_may_hit(ray.org, ray.dir, ray.tnear, kInf, p.o_box)) continue;
        ++st.rays.primary;
        const std::optional<Hit> hit = intersect(p.o.handle(), ray);
        if (!hit) continue;
        // The warped sample's distance along this ray (its view depth over the cosine).
        const std::uint64_t k = zbuffer_[q];
        const float behind = k == kEmpty ? kInf : depth_of(q) / glm::dot(ray.dir, p.to.forward());
        if (hit->t >= behind) continue;
        p.out.pixels()[q] = full_.shade(ray, hit, 0, st.rays);
        target_[q] = Target::Object;
        ++st.o_pixels;
      }
  });
}

void Warper::list_holes() {
  holes_.clear();
  for (const std::vector<std::uint32_t>& row : row_holes_)
    for (std::uint32_t q : row)
      if (target_[q] == Target::Hole) holes_.push_back(q);
}

int Warper::choose_hole_scale(std::size_t rays, int w, int h) {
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
    if (reps_.size() <= rays) break;
  }
  return scale;
}

float Warper::range_around(int x, int y, float radius) const {
  // The level whose blocks are at least `radius` wide: the block and its neighbours
  // cover every pixel that near.
  const float pixels = std::clamp(radius, 1.0f, static_cast<float>(1 << kRangeLevels));  // NaN-safe below too
  const int k = std::clamp(static_cast<int>(std::bit_width(static_cast<unsigned>(std::ceil(pixels)))), 1, kRangeLevels);
  const int bw = (positions_of_->width() + (1 << k) - 1) >> k;
  return static_cast<float>(halo_[k][static_cast<std::size_t>(y >> k) * bw + (x >> k)]) * (1.0f / 255.0f);
}

bool Warper::shadow_uniform(std::uint32_t p) const {
  const int w = positions_of_->width(), h = positions_of_->height();
  const int x = static_cast<int>(p % static_cast<std::uint32_t>(w)), y = static_cast<int>(p / static_cast<std::uint32_t>(w));
  for (int dy = -1; dy <= 1; ++dy)
    for (int dx = -1; dx <= 1; ++dx) {
      const int nx = std::clamp(x + dx, 0, w - 1), ny = std::clamp(y + dy, 0, h - 1);
      const std::size_t a = static_cast<std::size_t>(ny) * w + nx;
      if (objects_[a] != objects_[p] || visible_[a] != visible_[p]) return false;
    }
  return true;
}

namespace {

constexpr std::uint8_t kNoBucket = 0xFF;
constexpr int kRankRows = 8;  // the ranking's chunks of rows

// The half octave of change / kReshadeMinChange (>= 1): twice the exponent, plus the
// mantissa's top bit, from the float's bits.
inline int change_bucket(float change, int buckets) {
  const std::uint32_t bits = std::bit_cast<std::uint32_t>(change * (1.0f / kReshadeMinChange));
  return std::min(static_cast<int>(bits >> 22) - 2 * 127, buckets - 1);
}

}  // namespace

void Warper::rank_candidates(Pass& p) {
  // Each warped pixel gets its predicted change: for the new eye where its object's
  // shading depends on the view (the re-shade), and what resampling could not reconstruct
  // (edges, fine detail: traced again). Those that count are ranked by a counting sort
  // over buckets of a half octave of change, most-changed first and in the order of the
  // rows within a bucket: a pass that buckets and counts each chunk of rows, then one
  // that places them.
  ranked_.clear();
  ranked_detail_.clear();
  if (!options_.reshade && !options_.detail) return;
  bucket_.resize(p.n);
  constexpr std::uint8_t kDetail = 0x80;  // the bucket's kind bit
  const int chunks = (p.h + kRankRows - 1) / kRankRows;
  chunk_counts_.assign(static_cast<std::size_t>(chunks) * 2 * kChangeBuckets, 0);
  const glm::vec3 old_eye = p.g.state.camera.eye, new_eye = p.camera.eye;
  const bool sky = scene_.desc().sky.has_value();
  const int sw = p.g.width();
  const int bw1 = (sw + 1) >> 1;
  // In locals: the byte stores (bucket_) could otherwise alias the members and reload them.
  const Target* const kinds = target_.data();
  const std::uint32_t* const sources = source_of_.data();
  const std::uint16_t* const objects = objects_.data();
  const std::uint8_t* const edges = edge_.data();
  const std::uint8_t* const halo1 = halo_[1].data();
  const std::uint8_t* const view_dependent = object_view_dependent_.data();
  const float* const highlight = object_highlight_.data();
  const float* const mirror = object_mirror_.data();
  const float* const parallax = parallax_.data();
  const float *const px = positions_.x.data(), *const py = positions_.y.data(), *const pz = positions_.z.data();
  std::uint8_t* const buckets = bucket_.data();
  glm::vec3* const out = p.out.pixels().data();
  const float pixel_angle = p.pixel_angle;
  const float source_per_target = static_cast<float>(p.sw) / static_cast<float>(p.w);
  const bool reshade = options_.reshade, reshade_all = options_.reshade_all, detail_on = options_.detail;
  static_assert(kRankRows % 2 == 0, "a chunk starts on an even row: the 2x2 blocks' first rows");
  tbb::parallel_for(0, chunks, [&](int chunk) {
    std::uint32_t* counts = chunk_counts_.data() + static_cast<std::size_t>(chunk) * 2 * kChangeBuckets;
    // The view's change at the even columns of the last even row, by column.
    std::vector<float> reuse_view(static_cast<std::size_t>(p.w), 0.0f);
    std::vector<std::uint16_t> reuse_object(static_cast<std::size_t>(p.w), GBuffer::kMiss);
    for (int y = chunk * kRankRows; y < std::min(p.h, (chunk + 1) * kRankRows); ++y) {
      if (!(y & 1)) std::fill(reuse_object.begin(), reuse_object.end(), GBuffer::kMiss);
      for (int x = 0; x < p.w; ++x) {
        const std::size_t q = static_cast<std::size_t>(y) * p.w + x;
        buckets[q] = kNoBucket;
        if (kinds[q] != Target::Warped || sources[q] == kNoSource) continue;
        const std::uint32_t sp = sources[q];
        const std::uint16_t obj = objects[sp];
        const int sx = static_cast<int>(sp % static_cast<std::uint32_t>(sw)),
                  sy = static_cast<int>(sp / static_cast<std::uint32_t>(sw));
        // The sky of the new direction: cheap, and exact.
        if (obj == GBuffer::kMiss && sky && reshade) out[q] = background_radiance(scene_.desc(), p.to.primary(x, y).dir);
        const float local = static_cast<float>(halo1[static_cast<std::size_t>(sy >> 1) * bw1 + (sx >> 1)]) * (1.0f / 255.0f);
        const float detail = detail_on ? local * (edges[sp] ? 1.0f : kDetailShare) : 0.0f;
        float view = 0.0f;
        if (reshade && obj != GBuffer::kMiss && view_dependent[obj]) {
          if (reshade_all) {
            view = kReshadeMinChange * 0x1p20f;  // every one, alike, in the top bucket
          } else if ((x & 1 || y & 1) && reuse_object[x & ~1] == obj) {
            // The view's change varies slowly over a surface: a 2x2 block's first pixel's
            // serves the block (on the same object), a quarter of the work.
            view = reuse_view[x & ~1];
          } else {
            // The turn of the view direction at the point: |a x b| / (|a| |b|), its sine.
            const glm::vec3 at(px[sp], py[sp], pz[sp]);
            const glm::vec3 a = at - old_eye, b = at - new_eye;
            const glm::vec3 axb = glm::cross(a, b);
            const float turn = std::sqrt(glm::dot(axb, axb) / std::max(glm::dot(a, a) * glm::dot(b, b), 1e-30f));
            const float motion = turn * parallax[sp] / pixel_angle;  // pixels, on screen
            view = highlight[obj] * turn;
            const float moved = mirror[obj] * std::min(motion, 1.0f);
            if (motion >= kReshadeMinMotionPx && moved >= kReshadeMinChange)
              view = std::max(view, moved * range_around(sx, sy, motion * source_per_target));
            if (!(x & 1) && !(y & 1)) {
              reuse_view[x] = view;
              reuse_object[x] = obj;
            }
          }
        }
        // A re-shade at the full resolution traces the pixel exactly: detail included.
        const bool as_view = view >= kReshadeMinChange && view >= detail;
        const float change = as_view ? view : detail;
        if (!(change >= kReshadeMinChange)) continue;
        const int bucket = change_bucket(change, kChangeBuckets);
        buckets[q] = static_cast<std::uint8_t>(bucket | (as_view ? 0 : kDetail));
        ++counts[(as_view ? 0 : kChangeBuckets) + bucket];
      }
    }
  });
  // Where each chunk's pixels of each bucket go: buckets from the most changed, chunks in order.
  std::vector<std::uint32_t> start(chunk_counts_.size());
  std::uint32_t totals[2] = {0, 0};
  for (int kind = 0; kind < 2; ++kind)
    for (int b = kChangeBuckets - 1; b >= 0; --b)
      for (int c = 0; c < chunks; ++c) {
        const std::size_t i = static_cast<std::size_t>(c) * 2 * kChangeBuckets + kind * kChangeBuckets + b;
        start[i] = totals[kind];
        totals[kind] += chunk_counts_[i];
      }
  ranked_.resize(totals[0]);
  ranked_detail_.resize(totals[1]);
  tbb::parallel_for(0, chunks, [&](int chunk) {
    std::uint32_t* next = start.data() + static_cast<std::size_t>(chunk) * 2 * kChangeBuckets;
    for (int y = chunk * kRankRows; y < std::min(p.h, (chunk + 1) * kRankRows); ++y)
      for (int x = 0; x < p.w; ++x) {
        const std::size_t q = static_cast<std::size_t>(y) * p.w + x;
        const std::uint8_t b = bucket_[q];
        if (b == kNoBucket) continue;
        if (b & kDetail)
          ranked_detail_[next[kChangeBuckets + (b & ~kDetail)]++] = static_cast<std::uint32_t>(q);
        else
          ranked_[next[b]++] = static_cast<std::uint32_t>(q);
      }
  });
}

glm::vec3 Warper::resampled(const Pass& p, int x, int y, std::uint32_t sp) const {
  const glm::vec3* px = p.source.pixels().data();
  const int w = p.sw, h = p.sh;
  const int sx0 = static_cast<int>(sp % static_cast<std::uint32_t>(w)), sy0 = static_cast<int>(sp / static_cast<std::uint32_t>(w));
  // Where the source is flat around the sample, its colour is the interpolation's.
  if (halo_[1][static_cast<std::size_t>(sy0 >> 1) * ((w + 1) >> 1) + (sx0 >> 1)] < kResampleMinRange) return px[sp];
  // The new camera's ray through the pixel's centre, where it reaches the sample's depth
  // in the source's view, seen from the source camera.
  const glm::vec3 dir = p.to.through(static_cast<float>(x) + 0.5f, static_cast<float>(y) + 0.5f);
  const float depth = depth_[sp];
  const float along = glm::dot(dir, p.from.forward());
  if (!(along > 0.0f) || !std::isfinite(depth)) return px[sp];
  const glm::vec3 s = p.from.project(p.to.eye() + ((depth - p.eye_depth) / along) * dir);
  if (!(s.z > 0.0f)) return px[sp];
  const float fx = s.x - 0.5f, fy = s.y - 0.5f;
  // Not the sample's neighbourhood (checked before any conversion to int: a point near
  // the eye's plane projects anywhere).
  if (!(std::abs(fx - static_cast<float>(sx0)) < 2.0f && std::abs(fy - static_cast<float>(sy0)) < 2.0f)) return px[sp];
  const int x0 = static_cast<int>(std::floor(fx)), y0 = static_cast<int>(std::floor(fy));
  if (std::abs(x0 - sx0) > 1 || std::abs(y0 - sy0) > 1) return px[sp];
  const float ax = fx - static_cast<float>(x0), ay = fy - static_cast<float>(y0);
  const std::uint16_t obj = objects_[sp];
  glm::vec3 sum(0.0f);
  float weight = 0.0f;
  for (int dy = 0; dy < 2; ++dy)
    for (int dx = 0; dx < 2; ++dx) {
      const int sx = x0 + dx, sy = y0 + dy;
      if (sx < 0 || sy < 0 || sx >= w || sy >= h) continue;
      const std::size_t a = static_cast<std::size_t>(sy) * w + sx;
      if (objects_[a] != obj || std::abs(depth_[a] - depth) > kSameSurfaceDepth * depth) continue;
      if (!p.classes.empty() && p.classes[a] == PixelClass::Object) continue;
      const float wt = (dx ? ax : 1.0f - ax) * (dy ? ay : 1.0f - ay);
      sum += wt * px[a];
      weight += wt;
    }
  return weight > 0.0f ? sum / weight : px[sp];
}

std::optional<glm::vec3> Warper::reshaded_colour(Pass& p, std::size_t q, WarpStats& st) const {
  const int x = static_cast<int>(q % p.w), y = static_cast<int>(q / p.w);
  const std::uint32_t sp = source_of_[q];
  const std::uint16_t obj = objects_[sp];
  const Ray ray = p.to.primary(x, y);
  ++st.rays.primary;
  const std::optional<Hit> hit = intersect(scene_.solo(obj).handle(), ray);
  if (!hit) {
    ++st.rays.primary;
    ++st.rehit_missed;
    return full_.trace(ray, 0, st.rays);
  }
  if (!material_view_dependent_[scene_.object(obj).mesh.materials[hit->prim]]) return std::nullopt;
  // R's shadows are the source point's where the re-hit is that point, give or take the
  // warp's resampling, and no shadow edge is near it; elsewhere traced.
  const glm::vec3 at = ray.org + hit->t * ray.dir;
  const glm::vec3 source_at(positions_.x[sp], positions_.y[sp], positions_.z[sp]);
  const bool near =
      shadow_uniform(sp) && glm::length(at - source_at) <= kReuseShadowPixels * ray.cone_spread * hit->t;
  st.shadows_traced += !near;
  return reshade(ray, *hit, near ? std::optional<LightMask>(visible_[sp]) : std::nullopt, p.o, p.o_box, st.rays);
}

void Warper::reshade_candidates(Pass& p, std::size_t rays, WarpStats& st) {
  // A warped pixel keeps the source's primary visibility (its object), but where that
  // object's shading depends on the view, the current camera's ray is re-hit against the
  // object alone (the split path's solo query: exact where the object is right) and
  // shaded anew, its highlights, reflections and refractions traced. Where the ray misses
  // the object (its silhouette moved), the pixel is traced fully. With more candidates
  // than rays: the finest scale whose blocks the rays cover, else the most-changed blocks
  // of the coarsest.
  const int w = p.w, h = p.h;
  int scale = 1;
  reshade_reps_.clear();
  st.reshade_candidates = ranked_.size();
  if (rays == 0 || ranked_.empty()) {
    st.reshade_left = ranked_.size();
    return;
  }
  for (int s : kReshadeScales) {
    scale = s;
    if (s == 1) {
      reshade_reps_ = ranked_;
    } else {
      const int bw = (w + s - 1) / s;
      reshade_block_.assign(static_cast<std::size_t>(bw) * ((h + s - 1) / s), kNoSource);
      reshade_reps_.clear();
      for (std::uint32_t q : ranked_) {
        std::uint32_t& rep = reshade_block_[static_cast<std::size_t>(q / w / s) * bw + (q % w) / s];
        if (rep == kNoSource) {
          rep = static_cast<std::uint32_t>(reshade_reps_.size());
          reshade_reps_.push_back(q);
        }
      }
    }
    if (reshade_reps_.size() <= rays) break;
  }
  const std::size_t traced = std::min(reshade_reps_.size(), rays);
  reshade_delta_.assign(traced, glm::vec3(kInf));  // inf: no change to pass on
  // The most-changed are chosen, then traced in the order of the image: neighbouring rays
  // find what they meet in the caches.
  in_order_.resize(traced);
  for (std::uint32_t i = 0; i < traced; ++i) in_order_[i] = i;
  std::sort(in_order_.begin(), in_order_.end(),
            [&](std::uint32_t a, std::uint32_t b) { return reshade_reps_[a] < reshade_reps_[b]; });
  const auto rays_start = std::chrono::steady_clock::now();
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, traced, 16), [&](const auto& r) {
    WarpStats& st = p.local.local();
    for (std::size_t k = r.begin(); k != r.end(); ++k) {
      const std::uint32_t i = in_order_[k];
      const std::uint32_t q = reshade_reps_[i];
      const std::uint64_t missed = st.rehit_missed;
      const std::optional<glm::vec3> c = reshaded_colour(p, q, st);
      ++st.reshaded;
      if (!c) continue;
      // A block's other pixels take this change only where the re-hit found the surface.
      if (st.rehit_missed == missed) reshade_delta_[i] = *c - p.out.pixels()[q];
      p.out.pixels()[q] = *c;
    }
  });
  st.rays_ms += ms_between(rays_start, std::chrono::steady_clock::now());
  st.reshade_scale = scale;
  if (scale == 1) {
    st.reshade_left = ranked_.size() - traced;
    return;
  }
  // The blocks' other candidates take the changes of the traced blocks around them,
  // blended bilinearly between the blocks' centres (a square of one change would show),
  // of those on their surface (its object, its depth within kSameSurfaceDepth).
  const int bw = (w + scale - 1) / scale, bh = (h + scale - 1) / scale;
  auto depth_of = [&](std::size_t q) { return std::bit_cast<float>(static_cast<std::uint32_t>(zbuffer_[q] >> 32)); };
  std::uint64_t upsampled = 0, left = 0;
  const float inv = 1.0f / static_cast<float>(scale);
  // Only candidates in a traced block or next to one can take a change: found by the
  // blocks, so that a few rays cost a few blocks' work, not a pass over all candidates.
  near_traced_.assign(static_cast<std::size_t>(bw) * bh, 0);
  for (std::size_t i = 0; i < traced; ++i) {
    const std::uint32_t q = reshade_reps_[i];
    const int bx = static_cast<int>(q % static_cast<std::uint32_t>(w)) / scale,
              by = static_cast<int>(q / static_cast<std::uint32_t>(w)) / scale;
    for (int ny = std::max(by - 1, 0); ny <= std::min(by + 1, bh - 1); ++ny)
      for (int nx = std::max(bx - 1, 0); nx <= std::min(bx + 1, bw - 1); ++nx)
        near_traced_[static_cast<std::size_t>(ny) * bw + nx] = 1;
  }
  for (std::uint32_t q : ranked_) {
    const int x = static_cast<int>(q % static_cast<std::uint32_t>(w)), y = static_cast<int>(q / static_cast<std::uint32_t>(w));
    if (!near_traced_[static_cast<std::size_t>(y / scale) * bw + x / scale]) {
      ++left;
      continue;
    }
    const std::uint32_t own = reshade_block_[static_cast<std::size_t>(y / scale) * bw + x / scale];
    if (own < traced && reshade_reps_[own] == q) continue;  // traced itself
    const float fx = (static_cast<float>(x) + 0.5f) * inv - 0.5f, fy = (static_cast<float>(y) + 0.5f) * inv - 0.5f;
    const int bx0 = static_cast<int>(std::floor(fx)), by0 = static_cast<int>(std::floor(fy));
    const float ax = fx - static_cast<float>(bx0), ay = fy - static_cast<float>(by0);
    const std::uint16_t obj = objects_[source_of_[q]];
    const float dq = depth_of(q);
    glm::vec3 sum(0.0f);
    float weight = 0.0f;
    for (int dy = 0; dy < 2; ++dy)
      for (int dx = 0; dx < 2; ++dx) {
        const int bx = bx0 + dx, by = by0 + dy;
        if (bx < 0 || by < 0 || bx >= bw || by >= bh) continue;
        const std::uint32_t rep = reshade_block_[static_cast<std::size_t>(by) * bw + bx];
        if (rep >= traced || !std::isfinite(reshade_delta_[rep].x)) continue;
        const std::uint32_t rq = reshade_reps_[rep];
        if (objects_[source_of_[rq]] != obj || zbuffer_[rq] == kEmpty ||
            std::abs(dq - depth_of(rq)) > kSameSurfaceDepth * depth_of(rq))
          continue;
        const float wt = (dx ? ax : 1.0f - ax) * (dy ? ay : 1.0f - ay) + 1e-6f;
        sum += wt * reshade_delta_[rep];
        weight += wt;
      }
    if (!(weight > 0.0f) || zbuffer_[q] == kEmpty) {
      ++left;
      continue;
    }
    p.out.pixels()[q] = glm::max(p.out.pixels()[q] + sum / weight, glm::vec3(0.0f));
    ++upsampled;
  }
  st.reshade_upsampled = upsampled;
  st.reshade_left = left;
}

void Warper::trace_detail(Pass& p, std::size_t rays, WarpStats& st) {
  // The most-changed edges and detail, traced exactly for the current camera.
  const std::size_t traced = std::min(rays, ranked_detail_.size());
  in_order_.assign(ranked_detail_.begin(), ranked_detail_.begin() + static_cast<std::ptrdiff_t>(traced));
  std::sort(in_order_.begin(), in_order_.end());  // in the order of the image, for the caches
  const auto rays_start = std::chrono::steady_clock::now();
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, traced, 32), [&](const auto& r) {
    WarpStats& local = p.local.local();
    for (std::size_t i = r.begin(); i != r.end(); ++i) {
      const std::uint32_t q = in_order_[i];
      ++local.rays.primary;
      p.out.pixels()[q] = full_.trace(p.to.primary(static_cast<int>(q % p.w), static_cast<int>(q / p.w)), 0, local.rays);
    }
  });
  st.rays_ms += ms_between(rays_start, std::chrono::steady_clock::now());
  st.detail_candidates = ranked_detail_.size();
  st.detail_traced = traced;
}

void Warper::trace_holes(Pass& p, std::size_t traced, int scale, WarpStats& total) {
  // Holes (or their blocks' representatives), traced exactly up to the budget, spread
  // evenly over them; a block's other holes take its colour.
  const int w = p.w;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, traced, 64), [&](const auto& r) {
    WarpStats& st = p.local.local();
    for (std::size_t i = r.begin(); i != r.end(); ++i) {
      const std::size_t q = reps_[traced == reps_.size() ? i : i * reps_.size() / traced];
      const int x = static_cast<int>(q % w), y = static_cast<int>(q / w);
      ++st.rays.primary;
      p.out.pixels()[q] = full_.trace(p.to.primary(x, y), 0, st.rays);
      target_[q] = Target::Traced;
    }
  });
  if (scale > 1) {
    const int bw = (w + scale - 1) / scale;
    for (std::uint32_t q : holes_) {
      const std::uint32_t rep = block_rep_[static_cast<std::size_t>(q / w / scale) * bw + (q % w) / scale];
      if (target_[q] != Target::Hole || target_[rep] != Target::Traced) continue;
      p.out.pixels()[q] = p.out.pixels()[rep];
      target_[q] = Target::HoleBlock;
      ++total.upsampled;
    }
  }
}

void Warper::fill(Pass& p) {
  // The holes left are filled from the nearest covered pixel of their row. Rows are
  // independent: filled side by side; the z-buffer is emptied for the next warp on the
  // way (nothing reads it any more).
  const int w = p.w, h = p.h;
  tbb::parallel_for(tbb::blocked_range<int>(0, h, 8), [&](const tbb::blocked_range<int>& rows) {
    std::uint64_t count = 0;
    for (int y = rows.begin(); y != rows.end(); ++y) {
      const std::size_t row = static_cast<std::size_t>(y) * w;
      for (int x = 0; x < w; ++x) zbuffer_[row + x] = kEmpty;
      int last = -1;
      for (int x = 0; x < w; ++x) {
        if (target_[row + x] != Target::Hole) {
          last = x;
          continue;
        }
        int next = x;
        while (next < w && target_[row + next] == Target::Hole) ++next;
        const int from_x = last >= 0 ? last : (next < w ? next : -1);
        for (int f = x; f < next; ++f) {
          p.out.pixels()[row + f] = from_x >= 0 ? p.out.pixels()[row + from_x] : scene_.desc().background;
          ++count;
        }
        x = next - 1;
      }
    }
    p.local.local().filled += count;
  });
}

WarpStats Warper::warp(const GBuffer& g, const Image& source, std::span<const PixelClass> classes,
                       const InstanceSet& o, const Camera& camera, Image& out, const WarpBudget& spend) {
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  const int sw = g.width(), sh = g.height();
  if (source.width() != sw || source.height() != sh) throw Error("warp: the source frame is not the G-buffer's size");
  if (!classes.empty() && classes.size() != g.pixels()) throw Error("warp: pixel classes of another size");
  // The target's size: `out`'s where it has one (a navigation scale), else the source's.
  if (out.width() <= 0 || out.height() <= 0) out = Image(sw, sh);
  const int w = out.width(), h = out.height();
  const std::size_t n = static_cast<std::size_t>(w) * h;
  if (zbuffer_.size() != n) {
    // Empty from here on: each warp empties it again as it finishes (the fill pass).
    zbuffer_.assign(n, kEmpty);
  }
  WarpStats total;
  total.distance = camera_distance(scene_, g.state.camera, camera);
  if (options_.refuse && (total.refused = warp_refusal(total.distance))) return total;

  Pass p{g, source, classes, o, camera, out, w, h, n, sw, sh, CameraRays(g.state.camera, sw, sh), CameraRays(camera, w, h),
         0.0f, 0.0f, {}, {}};
  p.pixel_angle = p.to.pixel_spread();
  p.eye_depth = glm::dot(camera.eye - g.state.camera.eye, p.from.forward());
  for (ObjectId id : o.members()) p.o_box.add(scene_.world_bounds(id));
  p.o_box = expanded(p.o_box, kCullEpsilons * scene_.epsilon());

  prepare_source(g, source, total);
  auto t = Clock::now();
  auto lap = [&](double& into) {
    const auto now = Clock::now();
    into = ms_between(t, now);
    t = now;
  };
  splat(p);
  lap(total.splat_ms);
  resolve(p);
  lap(total.resolve_ms);
  trace_o(p);
  lap(total.o_ms);
  list_holes();

  rank_candidates(p);
  lap(total.plan_ms);
  // The rays this warp may trace, from the time left: holes first, then the re-shade.
  const double left_ms = spend.ms - ms_between(t0, Clock::now()) - spend.finish_ms;
  const bool timed = std::isfinite(spend.ms);
  auto rays_for = [](double ms, double ns) {
    return ms <= 0.0 ? std::size_t{0} : static_cast<std::size_t>(std::min(ms * 1e6 / std::max(ns, 1.0), 1e12));
  };
  // Out of time, the holes are still traced at the coarsest scale: refusing the warp for
  // them would cost a reduced-resolution trace of the whole frame instead.
  std::size_t hole_rays = timed ? std::min(budget_, rays_for(left_ms, spend.hole_ns)) : budget_;
  if (timed && options_.coarse_holes) {
    choose_hole_scale(0, w, h);  // the coarsest's blocks
    hole_rays = std::max(hole_rays, reps_.size());
  }
  const int scale = choose_hole_scale(hole_rays, w, h);
  const std::size_t traced = std::min(reps_.size(), hole_rays);
  // A frame that would be more than a little fill is not warped: fill is for cracks, not
  // for disocclusions.
  const double fill_share = reps_.empty() ? 0.0
                                          : static_cast<double>(holes_.size()) * static_cast<double>(reps_.size() - traced) /
                                                static_cast<double>(reps_.size());
  const double max_fill = timed ? kMaxWarpFillFractionTimed : kMaxWarpFillFraction;
  if (options_.refuse && fill_share > max_fill * static_cast<double>(n)) {
    total.refused = "holes beyond the budget";
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 4096), [&](const auto& r) {
      for (std::size_t q = r.begin(); q != r.end(); ++q) zbuffer_[q] = kEmpty;
    });
    return total;
  }
  // The view's re-shade and the detail share the rays left: the re-shade at least
  // kReshadeShare where both want more than there is.
  const std::size_t rays =
      timed ? rays_for(left_ms - static_cast<double>(traced) * spend.hole_ns * 1e-6, spend.reshade_ns)
            : ranked_.size() + ranked_detail_.size();
  const std::size_t view_rays =
      std::max(rays > ranked_detail_.size() ? rays - ranked_detail_.size() : std::size_t{0},
               static_cast<std::size_t>(kReshadeShare * static_cast<float>(rays)));
  reshade_candidates(p, std::min(view_rays, rays), total);
  trace_detail(p, rays - std::min(total.reshaded, rays), total);
  lap(total.reshade_ms);
  trace_holes(p, traced, scale, total);
  lap(total.holes_ms);
  total.holes = holes_.size();
  total.retraced = traced;
  total.hole_scale = scale;
  fill(p);
  lap(total.finish_ms);

  for (const WarpStats& s : p.local) {
    total.warped += s.warped;
    total.cracks += s.cracks;
    total.o_pixels += s.o_pixels;
    total.reshaded += s.reshaded;
    total.rehit_missed += s.rehit_missed;
    total.shadows_traced += s.shadows_traced;
    total.filled += s.filled;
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

double psnr(const Image8& a, const Image8& b) {
  if (a.width != b.width || a.height != b.height || a.rgb.size() != b.rgb.size())
    throw Error("psnr: images of different sizes");
  double se = 0.0;
  for (std::size_t i = 0; i < a.rgb.size(); ++i) {
    const double d = (static_cast<double>(a.rgb[i]) - static_cast<double>(b.rgb[i])) / 255.0;
    se += d * d;
  }
  if (se == 0.0) return std::numeric_limits<double>::infinity();
  return 10.0 * std::log10(static_cast<double>(a.rgb.size()) / se);
}

double psnr(const Image& image, const Image& reference) {
  if (image.width() != reference.width() || image.height() != reference.height())
    throw Error("psnr: images of different sizes");
  return psnr(to_srgb8(image), to_srgb8(reference));
}

}  // namespace splitray
