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

// May a ray from some origin in `origins`, with some direction in `dirs`, meet `box` at a
// parameter s in [0, smax]? Interval arithmetic per axis: a + s d for s >= 0 ranges over
// [origins.lo + s dirs.lo, origins.hi + s dirs.hi]; each axis bounds s on one side.
inline bool beam_may_hit(const Bounds& origins, const Bounds& dirs, float smax, const Bounds& box) {
  if (origins.empty() || box.empty()) return false;
  float s0 = 0.0f, s1 = smax;
  for (int i = 0; i < 3; ++i) {
    // origins.lo + s dirs.lo <= box.hi
    const float c1 = box.hi[i] - origins.lo[i], k1 = dirs.lo[i];
    if (k1 > 0.0f)
      s1 = std::min(s1, c1 / k1);
    else if (k1 < 0.0f)
      s0 = std::max(s0, c1 / k1);
    else if (c1 < 0.0f)
      return false;
    // origins.hi + s dirs.hi >= box.lo
    const float c2 = box.lo[i] - origins.hi[i], k2 = dirs.hi[i];
    if (k2 > 0.0f)
      s0 = std::max(s0, c2 / k2);
    else if (k2 < 0.0f)
      s1 = std::min(s1, c2 / k2);
    else if (c2 > 0.0f)
      return false;
    if (s0 > s1) return false;
  }
  return true;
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
      : origins_{org - pos_margin, org + pos_margin}, dirs_{dir - dir_margin, dir + dir_margin}, smax_(smax),
        finite_(std::isfinite(smax)) {
    if (finite_) {
      const glm::vec3 end = org + smax * dir;
      const float grow = pos_margin + smax * dir_margin;
      box_ = {glm::min(org, end) - grow, glm::max(org, end) + grow};
    }
  }
  bool may_hit(const Bounds& box) const {
    if (box.empty()) return false;
    if (finite_ && !overlaps(box_, box)) return false;
    return beam_may_hit(origins_, dirs_, smax_, box);
  }

 private:
  Bounds origins_, dirs_;
  float smax_;
  bool finite_;
  Bounds box_;
};

inline bool segment_may_hit(const glm::vec3& org, const glm::vec3& dir, float smax, float pos_margin,
                            float dir_margin, const Bounds& box) {
  return SegmentTest(org, dir, smax, pos_margin, dir_margin).may_hit(box);
}

}  // namespace splitray
