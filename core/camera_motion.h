// How a pinhole camera moves between two cameras and on past them: as a rigid body, its
// frame (eye and axes) carried by the one screw motion (a rotation about an axis in space
// with a slide along it) that takes the first camera's frame to the second's. An orbit
// about a target stays on its circle, a dolly on its line, a turn in place stays in
// place. Timed scripts interpolate with it; the interact node extrapolates with it, to
// ask the precompute node for where the camera will be when the G-buffer is used.
#pragma once

#include "core/scene_desc.h"

namespace splitray {

// The camera a fraction `f` of the way from `a` (0) to `b` (1) along the screw motion
// between their frames; f > 1 goes on as far again per unit, f < 0 back. The distance to
// the target and the field of view go linearly (the distance kept positive), the up
// vector is the frame's. f = 0 gives `a` and f = 1 gives `b` as they are. Off-axis
// cameras (a screen) move their eye on its line and keep a's screen until f reaches 1.
Camera camera_along(const Camera& a, const Camera& b, double f);

// The camera at time `t` of one that was `a` at `ta` and `b` at `tb` (ta < tb), moving
// at the same speed: camera_along(a, b, (t - ta) / (tb - ta)). `b` where ta >= tb.
Camera camera_at(const Camera& a, double ta, const Camera& b, double tb, double t);

}  // namespace splitray
