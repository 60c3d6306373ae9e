#include "warp.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include "camera.h"
#include "culling.h"
#include "error.h"

namespace splitray {

namespace {

constexpr std::uint64_t kEmpty = ~std::uint64_t{0};
constexpr float kInf = std::numeric_limits<float>::infinity();

// A positive float's bits order like the float: the z-test is an integer minimum.
std::uint64_t key(float depth, std::uint32_t source) {
  return (static_cast<std::uint64_t>(std::bit_cast<std::uint32_t>(depth)) << 32) | source;
}

void atomic_min(std::atomic<std::uint64_t>& a, std::uint64_t v) {
  std::uint64_t cur = a.load(std::memory_order_relaxed);
  while (v < cur && !a.compare_exchange_weak(cur, v, std::memory_order_relaxed)) {
  }
}

}  // namespace

Warper::Warper(const Scene& scene, int depth, std::size_t budget) : scene_(scene), full_(scene, depth), budget_(budget) {}

WarpStats Warper::warp(const GBuffer& g, const Image& source, std::span<const PixelClass> classes,
                       const InstanceSet& o, const Camera& camera, Image& out) {
  const int w = g.width(), h = g.height();
  const std::size_t n = g.pixels();
  if (source.width() != w || source.height() != h) throw Error("warp: the source frame is not the G-buffer's size");
  if (!classes.empty() && classes.size() != n) throw Error("warp: pixel classes of another size");
  if (out.width() != w || out.height() != h) out = Image(w, h);
  if (zbuffer_.size() != n) {
    // Empty from here on: each warp empties it again as it finishes (the fill pass).
    zbuffer_ = std::vector<std::atomic<std::uint64_t>>(n);
    for (auto& z : zbuffer_) z.store(kEmpty, std::memory_order_relaxed);
  }
  const CameraRays from(g.state.camera, w, h), to(camera, w, h);
  // Rays that left the scene are splatted as points very far along them.
  const Bounds scene_box = scene_.desc().bounds();
  const float far = 1e4f * std::max(1.0f, scene_box.empty() ? 1.0f : glm::length(scene_box.extent()));

  if (positions_of_ != &g || !(positions_camera_ == g.state.camera) || positions_.size() != n) {
    positions_.resize(n);
    tbb::parallel_for(tbb::blocked_range<int>(0, h, 8), [&](const tbb::blocked_range<int>& rows) {
      for (int y = rows.begin(); y != rows.end(); ++y)
        for (int x = 0; x < w; ++x) {
          const std::size_t p = static_cast<std::size_t>(y) * w + x;
          const Ray ray = from.primary(x, y);
          positions_[p] = ray.org + (std::isfinite(g.primary_t[p]) ? g.primary_t[p] : far) * ray.dir;
        }
    });
    positions_of_ = &g;
    positions_camera_ = g.state.camera;
  }

  // 1. Forward splat with a z-test, each source pixel to the target pixel it lands in.
  tbb::parallel_for(tbb::blocked_range<int>(0, h, 8), [&](const tbb::blocked_range<int>& rows) {
    for (int y = rows.begin(); y != rows.end(); ++y)
      for (int x = 0; x < w; ++x) {
        const std::size_t p = static_cast<std::size_t>(y) * w + x;
        if (!classes.empty() && classes[p] == PixelClass::Object) continue;
        const glm::vec3 s = to.project(positions_[p]);
        if (!(s.z > 0.0f) || !(s.x >= 0.0f && s.x < static_cast<float>(w) && s.y >= 0.0f && s.y < static_cast<float>(h)))
          continue;
        const std::size_t q = static_cast<std::size_t>(s.y) * w + static_cast<std::size_t>(s.x);
        atomic_min(zbuffer_[q], key(s.z, static_cast<std::uint32_t>(p)));
      }
  });

  // 2. Resolve, and fill cracks: an empty pixel between two samples of one surface
  // (left and right, or above and below, at depths within 5%) takes their mean.
  auto depth_of = [&](std::size_t q) { return std::bit_cast<float>(static_cast<std::uint32_t>(zbuffer_[q] >> 32)); };
  auto filled = [&](int x, int y) {
    return x >= 0 && y >= 0 && x < w && y < h && zbuffer_[static_cast<std::size_t>(y) * w + x] != kEmpty;
  };
  tbb::enumerable_thread_specific<WarpStats> local;
  hole_.resize(n);
  std::vector<std::uint8_t>& hole = hole_;
  tbb::parallel_for(tbb::blocked_range<int>(0, h, 8), [&](const tbb::blocked_range<int>& rows) {
    WarpStats& st = local.local();
    for (int y = rows.begin(); y != rows.end(); ++y)
      for (int x = 0; x < w; ++x) {
        const std::size_t q = static_cast<std::size_t>(y) * w + x;
        const std::uint64_t k = zbuffer_[q].load(std::memory_order_relaxed);
        hole[q] = 0;
        if (k != kEmpty) {
          out.pixels()[q] = source.pixels()[k & 0xFFFFFFFFu];
          ++st.warped;
          continue;
        }
        // A crack: at least three of the eight neighbours are covered, and the front-most
        // of them lie on one surface (within 5% in depth): the mean of those fills it.
        // Where neighbours differ in depth (a disocclusion) it stays a hole.
        float front = kInf;
        int covered = 0;
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx)
            if ((dx || dy) && filled(x + dx, y + dy)) {
              ++covered;
              front = std::min(front, depth_of(static_cast<std::size_t>(y + dy) * w + (x + dx)));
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
        if (crack)
          ++st.cracks;
        else
          hole[q] = 1;
      }
  });

  WarpStats total;
  // 3. O at the current camera, composited by depth against the warped samples; where O
  // is in front, a hole is no hole.
  Bounds o_box;
  for (ObjectId id : o.members()) o_box.add(scene_.world_bounds(id));
  o_box = expanded(o_box, kCullEpsilons * scene_.epsilon());
  if (!o_box.empty()) {
    // O's rectangle on the new screen; all of it if O reaches behind the eye.
    int rx0 = 0, ry0 = 0, rx1 = w - 1, ry1 = h - 1;
    float lo_x = kInf, lo_y = kInf, hi_x = -kInf, hi_y = -kInf;
    bool behind = false;
    for (int i = 0; i < 8; ++i) {
      const glm::vec3 s = to.project({(i & 1) ? o_box.hi.x : o_box.lo.x, (i & 2) ? o_box.hi.y : o_box.lo.y,
                                      (i & 4) ? o_box.hi.z : o_box.lo.z});
      behind = behind || s.z <= 0.0f;
      lo_x = std::min(lo_x, s.x), hi_x = std::max(hi_x, s.x), lo_y = std::min(lo_y, s.y), hi_y = std::max(hi_y, s.y);
    }
    if (!behind) {
      rx0 = std::max(0, static_cast<int>(std::floor(lo_x)) - 1);
      ry0 = std::max(0, static_cast<int>(std::floor(lo_y)) - 1);
      rx1 = std::min(w - 1, static_cast<int>(std::ceil(hi_x)) + 1);
      ry1 = std::min(h - 1, static_cast<int>(std::ceil(hi_y)) + 1);
    }
    tbb::parallel_for(tbb::blocked_range<int>(ry0, std::max(ry0, ry1 + 1), 4), [&](const tbb::blocked_range<int>& rows) {
      WarpStats& st = local.local();
      for (int y = rows.begin(); y != rows.end(); ++y)
        for (int x = rx0; x <= rx1; ++x) {
          const std::size_t q = static_cast<std::size_t>(y) * w + x;
          const Ray ray = to.primary(x, y);
          if (!ray_may_hit(ray.org, ray.dir, ray.tnear, kInf, o_box)) continue;
          ++st.rays.primary;
          const std::optional<Hit> hit = intersect(o.handle(), ray);
          if (!hit) continue;
          // The warped sample's distance along this ray (its view depth over the cosine).
          const std::uint64_t k = zbuffer_[q].load(std::memory_order_relaxed);
          const float behind = k == kEmpty ? kInf : depth_of(q) / glm::dot(ray.dir, to.forward());
          if (hit->t >= behind) continue;
          out.pixels()[q] = full_.shade(ray, hit, 0, st.rays);
          hole[q] = 3;  // O's
          ++st.o_pixels;
        }
    });
  }
  // 4. Holes, traced exactly up to the budget, spread evenly over them; the rest are
  // filled from the nearest covered pixel of their row.
  holes_.clear();
  for (std::size_t q = 0; q < n; ++q)
    if (hole[q] == 1) holes_.push_back(static_cast<std::uint32_t>(q));
  const std::size_t traced = std::min(holes_.size(), budget_);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, traced, 64), [&](const auto& r) {
    WarpStats& st = local.local();
    for (std::size_t i = r.begin(); i != r.end(); ++i) {
      const std::size_t q = holes_[traced == holes_.size() ? i : i * holes_.size() / traced];
      const int x = static_cast<int>(q % w), y = static_cast<int>(q / w);
      ++st.rays.primary;
      out.pixels()[q] = full_.trace(to.primary(x, y), 0, st.rays);
      hole[q] = 2;  // exact
    }
  });
  total.holes = holes_.size();
  total.retraced = traced;
  // Rows are independent: filled side by side; the z-buffer is emptied for the next warp
  // on the way (nothing reads it any more).
  std::atomic<std::uint64_t> filled_count{0};
  tbb::parallel_for(tbb::blocked_range<int>(0, h, 8), [&](const tbb::blocked_range<int>& rows) {
    std::uint64_t count = 0;
    for (int y = rows.begin(); y != rows.end(); ++y) {
      const std::size_t row = static_cast<std::size_t>(y) * w;
      for (int x = 0; x < w; ++x) zbuffer_[row + x].store(kEmpty, std::memory_order_relaxed);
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
    total.rays += s.rays;
  }
  return total;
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
