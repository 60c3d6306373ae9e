// Depth-image warping: while the camera moves away from the one a G-buffer was computed
// for, R's stored image is forward-warped to the current camera with its depth, holes are
// ray-traced exactly within a per-frame budget, and O is traced at the current camera and
// composited by depth. Warped pixels keep their primary visibility (which object) but what
// depends on the view is shaded anew for the current camera: the warped primary is
// re-hit against its own object alone and shaded with its highlights, reflections and
// refractions traced. The one stage of splitray that approximates (docs/warping.md): a
// warp that would be mostly guesswork is refused, and the benchmark measures the error
// against the full trace.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include <tbb/enumerable_thread_specific.h>

#include "core/gbuffer.h"
#include "core/split_update.h"
#include "core/tracer.h"

namespace splitray {

// The rule that decides whether a frame may be warped (docs/warping.md). Beyond these the
// frame is traced fully instead: a forward warp's visibility is only as good as the
// source's view of the surfaces, and fill is for cracks, not disocclusions.
inline constexpr double kMaxWarpTurnDeg = 15.0;       // rotation of the camera from the source's
inline constexpr double kMaxWarpMove = 0.1;           // eye translation, over the scene's size
inline constexpr double kMaxWarpFovChangeDeg = 1.0;   // a zoom magnifies: cracks, not surfaces
inline constexpr double kMaxWarpFillFraction = 0.002; // holes over the budget, filled from neighbours
// Where the budget does not cover the holes, they are traced at a reduced resolution: one
// ray a block of scale x scale pixels, the finest scale that the budget covers.
inline constexpr int kHoleScales[] = {1, 2, 4};
// A re-shaded pixel takes R's shadows from its source point (the G-buffer's R-visible
// lights) where the re-hit lies within this many pixel footprints of it; else traces them.
inline constexpr float kReuseShadowPixels = 2.0f;

// How far a camera is from another, as the warp rule measures it.
struct CameraDistance {
  double turn_deg = 0.0;       // the angle of the rotation between the two views (yaw, pitch and roll)
  double move = 0.0;           // |eye - eye'| over the scene's size (its bounds' diagonal)
  double fov_change_deg = 0.0; // |fov - fov'|; infinite where one has an off-axis screen and they differ
  // The largest share of the rule's allowance used (turn, move, field of view): <= 1 may
  // be warped; the smaller, the nearer. Sources are compared by it.
  double share() const;
};
// The scene's size that moves are measured against: its bounds' diagonal (1 if empty).
float scene_size(const Scene& scene);
CameraDistance camera_distance(const Scene& scene, const Camera& from, const Camera& to);
// Why a warp over `d` is refused, or nullptr where the rule allows it.
const char* warp_refusal(const CameraDistance& d);

// Whether shading at a hit of material `m` depends on where it is seen from enough to be
// shaded anew: mirror reflection, refraction, a clear coat, a texture that can give any
// of these, or a highlight of at least kReshadeMinWeight (a fainter one, a matte floor's
// sheen, moves little with the view and stays as warped: part of the measured error).
inline constexpr float kReshadeMinWeight = 0.15f;
bool view_dependent(const Material& m);

struct WarpOptions {
  // Warped pixels on view-dependent surfaces are shaded anew for the current camera. Off:
  // their colour is the source's, seen from the old camera (what the benchmark compares).
  bool reshade = true;
  // The warp refuses (warp_refusal, and holes over kMaxWarpFillFraction) and says why.
  // Off: every frame is warped, however far (the benchmark measures what that gives).
  bool refuse = true;
  // Holes over the budget are traced at a reduced resolution before any is filled. Off:
  // only at the full resolution, the rest filled.
  bool coarse_holes = true;
};

struct WarpStats {
  const char* refused = nullptr; // why this frame was not warped (then nothing else is set but distance)
  CameraDistance distance;       // of the current camera from the source's
  std::uint64_t warped = 0;      // pixels covered by a warped sample
  std::uint64_t cracks = 0;      // empty pixels between samples of one surface, filled from them
  std::uint64_t holes = 0;       // pixels no sample reached (disocclusions, screen edges)
  std::uint64_t retraced = 0;    // holes ray-traced exactly for the current camera
  std::uint64_t filled = 0;      // holes over the budget, filled from neighbours
  int hole_scale = 1;            // the holes were traced one ray a block of hole_scale^2 pixels
  std::uint64_t upsampled = 0;   // holes that took their block's traced colour (hole_scale > 1)
  std::uint64_t o_pixels = 0;    // pixels where O, traced at the current camera, is in front
  std::uint64_t reshaded = 0;    // warped pixels on view-dependent surfaces, shaded for the current camera
  std::uint64_t rehit_missed = 0; // of those, where the ray misses the source's object: traced fully
  std::uint64_t shadows_traced = 0; // of those, re-hit away from the source's point: R's shadows traced too
  RayCounts rays;                // rays of the re-traced holes and of O
};

class Warper {
 public:
  // `budget`: how many holes a frame may ray-trace; the rest are filled.
  Warper(const Scene& scene, int depth, std::size_t budget, WarpOptions options = {});

  // Warps `source`, the last exact frame of `gbuffer`'s camera (its composite, so that
  // O's shadows and reflections on R come along), to `camera` (same image size). O's own
  // pixels in it (`classes`) are left out: O is traced at the current camera instead (the
  // instance set `o`, at its current transforms) and composited by depth. Holes are
  // traced exactly up to the budget. Re-shaded pixels take R's shadows from the source's
  // point (the G-buffer's R-visible lights) and test O's at the new one. Writes the frame into `out`, unless the warp is
  // refused (WarpStats::refused): then `out` holds no frame.
  WarpStats warp(const GBuffer& gbuffer, const Image& source, std::span<const PixelClass> classes,
                 const InstanceSet& o, const Camera& camera, Image& out);

  std::size_t budget() const { return budget_; }

 private:
  const Scene& scene_;
  Tracer full_;
  std::size_t budget_;
  WarpOptions options_;
  std::vector<std::uint8_t> object_view_dependent_;  // per object: any of its materials is
  std::vector<std::uint8_t> material_view_dependent_;
  // Per target pixel: the source pixel it shows (cracks: a neighbour's); kept to re-shade.
  std::vector<std::uint32_t> source_of_;
  // Per target pixel: depth bits << 32 | source pixel. Written through std::atomic_ref
  // where bands of the splat may meet, with plain stores where they do not.
  std::vector<std::uint64_t> zbuffer_;
  struct Sample {
    std::uint64_t key;     // as in zbuffer_
    std::uint32_t target;  // the target pixel
  };
  // Per thread: the samples of the splat that land outside their band's window of rows.
  tbb::enumerable_thread_specific<std::vector<Sample>> outside_window_;
  std::vector<PixelClass> no_classes_;  // a row of PixelClass::Reused
  std::vector<std::uint32_t> holes_;
  std::vector<std::vector<std::uint32_t>> row_holes_;  // per target row: the resolve's holes, in order
  std::vector<std::uint32_t> reps_;       // the holes traced for their blocks (all holes at scale 1)
  std::vector<std::uint32_t> block_rep_;  // per block of the hole scale: its representative hole
  std::vector<std::uint8_t> hole_;  // per target pixel: 0 covered, 1 hole, 2 traced, 3 O, 4 a traced block's
  // The source's world positions and what the re-shade takes from its G-buffer, computed
  // once per source (a camera motion warps the same source many times).
  struct Points {
    std::vector<float> x, y, z;  // structure of arrays: the splat projects a row at a time
  } positions_;
  std::vector<std::uint16_t> objects_;  // the source's primary objects (GBuffer::kMiss: none)
  std::vector<std::uint16_t> visible_;  // and their R-visible lights (GBuffer::visible)
  std::vector<std::uint8_t> shadow_uniform_;  // 1: the 8 neighbours have the same object and lights
  // Which source they are of.
  // (a G-buffer precomputed again in place is another source where its state differs).
  const GBuffer* positions_of_ = nullptr;
  ViewState positions_state_;

  // Shades the current camera's `ray` at `hit` (on the source pixel's object): the
  // lights R lets reach the source's point (`r_visible`), less those O now blocks at the
  // new point; the reflected and refracted rays traced against the whole scene.
  // Without `r_visible` (the re-hit is elsewhere on the object), every shadow ray is traced.
  glm::vec3 reshade(const Ray& ray, const Hit& hit, std::optional<LightMask> r_visible, const InstanceSet& o,
                    const Bounds& o_box, RayCounts& counts) const;
  // The radiance of a primary hit's reflected and refracted rays (zero where none).
  std::pair<glm::vec3, glm::vec3> children(const LocalShading& s, RayCounts& counts) const;
};

// PSNR in dB of `image` against `reference` on display values (sRGB-encoded, clamped to
// [0, 1]); infinity when they are equal.
double psnr(const Image& image, const Image& reference);

}  // namespace splitray
