// Conservative tests that say whether a ray segment may meet a box, cheap enough to run
// for every stored ray of every pixel before anything asks Embree.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>

#include <glm/glm.hpp>

#include "core/scene_desc.h"

namespace splitray {

inline Bounds expanded(const Bounds& b, float by) {
  if (b.empty()) return b;
  return {b.lo - glm::vec3(by), b.hi + glm::vec3(by)};
}

inline bool overlaps(const Bounds& a, const Bounds& b) {
  return !a.empty() && !b.empty() && a.lo.x <= b.hi.x && b.lo.x <= a.hi.x && a.lo.y <= b.hi.y && b.lo.y <= a.hi.y &&
         a.lo.z <= b.hi.z && b.lo.z <= a.hi.z;
}

// x, y and z in three lanes of a vector of four (GCC's and Clang's vector extensions), so
// that the tests below run their three axes at once, without a branch per axis: culling
// runs them for every stored ray that a block's bounds let through, and branches on the
// signs of scattered directions are mispredicted about half the time. Lane 3 is ignored.
using Lanes = float __attribute__((vector_size(16)));
inline Lanes lanes(const glm::vec3& v) { return Lanes{v.x, v.y, v.z, 0.0f}; }

// Whether boxes [alo, ahi] and [blo, bhi] are apart on some axis.
inline bool apart(Lanes alo, Lanes ahi, Lanes blo, Lanes bhi) {
  const auto out = (alo > bhi) | (blo > ahi);
  return out[0] | out[1] | out[2];
}

// May a ray from some origin in [olo, ohi], with some direction in [dlo, dhi], meet box
// [blo, bhi] at a parameter s in [0, smax]? Interval arithmetic per axis: a + s d for s >= 0
// ranges over [olo + s dlo, ohi + s dhi]; each axis bounds s on one side, or rules the box
// out where a direction bound is 0.
inline bool beam_may_hit(Lanes olo, Lanes ohi, Lanes dlo, Lanes dhi, float smax, Lanes blo, Lanes bhi) {
  const Lanes zero{}, inf = zero + std::numeric_limits<float>::infinity();
  // olo + s dlo <= bhi: s <= q1 where dlo > 0, s >= q1 where dlo < 0.
  const Lanes c1 = bhi - olo, q1 = c1 / dlo;
  // ohi + s dhi >= blo: s >= q2 where dhi > 0, s <= q2 where dhi < 0.
  const Lanes c2 = blo - ohi, q2 = c2 / dhi;
  const Lanes up1 = dlo > zero ? q1 : inf, up2 = dhi < zero ? q2 : inf;
  const Lanes low1 = dlo < zero ? q1 : -inf, low2 = dhi > zero ? q2 : -inf;
  const Lanes up = up1 < up2 ? up1 : up2, low = low1 > low2 ? low1 : low2;
  const auto stuck = ((dlo == zero) & (c1 < zero)) | ((dhi == zero) & (c2 > zero));
  if (stuck[0] | stuck[1] | stuck[2]) return false;
  return std::max({0.0f, low[0], low[1], low[2]}) <= std::min({smax, up[0], up[1], up[2]});
}

// The same for boxes of origins and directions.
inline bool beam_may_hit(const Bounds& origins, const Bounds& dirs, float smax, const Bounds& box) {
  if (origins.empty() || box.empty()) return false;
  return beam_may_hit(lanes(origins.lo), lanes(origins.hi), lanes(dirs.lo), lanes(dirs.hi), smax, lanes(box.lo),
                      lanes(box.hi));
}

// The exact slab test of one ray against a box, for t in [tnear, tfar].
inline bool ray_may_hit(const glm::vec3& org, const glm::vec3& dir, float tnear, float tfar, const Bounds& box) {
  if (box.empty()) return false;
  float t0 = tnear, t1 = tfar;
  for (int i = 0; i < 3; ++i) {
    const float inv = 1.0f / dir[i];
    float a = (box.lo[i] - org[i]) * inv, b = (box.hi[i] - org[i]) * inv;
    if (std::isnan(a) || std::isnan(b)) {  // dir[i] == 0 and org on a slab plane
      if (org[i] < box.lo[i] || org[i] > box.hi[i]) return false;
      continue;
    }
    if (a > b) std::swap(a, b);
    t0 = std::max(t0, a);
    t1 = std::min(t1, b);
    if (t0 > t1) return false;
  }
  return true;
}

// May a ray from some origin within pos_margin (per axis) of `org`, with some direction
// within dir_margin (per axis) of `dir`, meet a box at a parameter s in [0, smax] (smax may
// be infinite)? What Beam::may_hit answers for one segment widened so, without building
// the beam: a finite segment's points o' + s d' lie within pos_margin + s dir_margin of
// its box on every axis, which must meet the box first; then the interval test of the
// beam. Set up once for a segment tested against several boxes.
class SegmentTest {
 public:
  SegmentTest(const glm::vec3& org, const glm::vec3& dir, float smax, float pos_margin, float dir_margin)
      : smax_(smax), finite_(std::isfinite(smax)) {
    const Lanes o = lanes(org), d = lanes(dir);
    olo_ = o - pos_margin;
    ohi_ = o + pos_margin;
    dlo_ = d - dir_margin;
    dhi_ = d + dir_margin;
    if (finite_) {
      const Lanes end = o + smax * d;
      const float grow = pos_margin + smax * dir_margin;
      blo_ = (o < end ? o : end) - grow;
      bhi_ = (o > end ? o : end) + grow;
    }
  }
  bool may_hit(const Bounds& box) const {
    if (box.empty()) return false;
    const Lanes lo = lanes(box.lo), hi = lanes(box.hi);
    if (finite_ && apart(blo_, bhi_, lo, hi)) return false;
    return beam_may_hit(olo_, ohi_, dlo_, dhi_, smax_, lo, hi);
  }

 private:
  Lanes olo_, ohi_, dlo_, dhi_;
  float smax_;
  bool finite_;
  Lanes blo_{}, bhi_{};
};

inline bool segment_may_hit(const glm::vec3& org, const glm::vec3& dir, float smax, float pos_margin,
                            float dir_margin, const Bounds& box) {
  return SegmentTest(org, dir, smax, pos_margin, dir_margin).may_hit(box);
}

}  // namespace splitray
