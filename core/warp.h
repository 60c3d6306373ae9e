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
#include <limits>
#include <optional>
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
// With a frame's time to keep (WarpBudget), more fill is taken before the frame falls to
// a reduced-resolution trace: a warp with some rows filled is still the sharper picture.
inline constexpr double kMaxWarpFillFractionTimed = 0.02;
// Where the budget does not cover the holes, they are traced at a reduced resolution: one
// ray a block of scale x scale pixels, the finest scale that the budget covers.
inline constexpr int kHoleScales[] = {1, 2, 4, 8};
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

// Which warped pixels are shaded anew (docs/warping.md, "The re-shade"). Each view-
// dependent pixel's change for the new eye is predicted from what the G-buffer holds: the
// angle between the old and the new view direction at its point, carried by its first
// reflected or refracted segment (s / (d + s) of it: a point s beyond a mirror d away
// moves by that share of the angle on screen), in pixels; the change it makes is the
// range of the source's colours over that many pixels around (a moved reflection of a
// smooth sky changes nothing), times the material's mirror weight. A highlight changes by
// the angle times its lobe's steepness. Pixels whose predicted change is at least
// kReshadeMinChange are re-shaded, most-changed first; a pure turn (the eye in place)
// changes none.
inline constexpr float kReshadeMinChange = 2.0f / 255.0f;  // in display values (0..1)
inline constexpr float kReshadeMinMotionPx = 0.25f;         // a reflection moved less is not re-shaded
// Where the budget does not cover every pixel to re-shade, one a block of scale x scale
// is, and the block's other pixels on the same surface take its change (the new colour
// less the warped one), so that their own diffuse detail stays.
inline constexpr int kReshadeScales[] = {1, 2, 4, 8};
// What resampling cannot reconstruct, whatever the camera did: a pixel at an edge (a
// 4-neighbour on another object, or kSameSurfaceDepth away in depth) may show the other
// side, by the range of colours around it; fine detail (the range within two pixels)
// by half of it. Such pixels are traced again, ranked with the re-shade by their change;
// where both want rays, the re-shade keeps at least kReshadeShare of them.
inline constexpr float kDetailShare = 0.5f;  // of the local range, off an edge
inline constexpr float kReshadeShare = 0.75f;
// A warped pixel's colour is the source's, resampled where its sample came from: the
// new camera's ray through the pixel's centre, at the source sample's depth, seen from
// the source camera, interpolated bilinearly over the source pixels on the same surface
// (object, and depth within kSameSurfaceDepth). A pure turn is then exact but for the
// interpolation; a nearest sample would be off by up to half a pixel.
inline constexpr float kSameSurfaceDepth = 0.05f;
// Where the source's colours around the sample vary by less than this (8-bit display
// values, over 2x2 blocks and their neighbours), the nearest sample is as good.
inline constexpr int kResampleMinRange = 8;

struct WarpOptions {
  // Warped pixels on view-dependent surfaces are shaded anew for the current camera. Off:
  // their colour is the source's, seen from the old camera (what the benchmark compares).
  bool reshade = true;
  // Warped colours are resampled where their samples came from (kSameSurfaceDepth). Off:
  // the nearest sample's (the warp before; the benchmark compares).
  bool resample = true;
  // Edges and fine detail that resampling cannot reconstruct are traced again. Off: left
  // as resampled (the benchmark compares).
  bool detail = true;
  // Every view-dependent pixel is re-shaded, whatever its predicted change (the rule
  // before the prediction; the benchmark compares).
  bool reshade_all = false;
  // The warp refuses (warp_refusal, and holes over kMaxWarpFillFraction) and says why.
  // Off: every frame is warped, however far (the benchmark measures what that gives).
  bool refuse = true;
  // Holes over the budget are traced at a reduced resolution before any is filled. Off:
  // only at the full resolution, the rest filled.
  bool coarse_holes = true;
};

// What a warp may spend (a frame budget's share for it, interact_node/frame_budget.h).
// The rays are decided once the splat, the resolve and O are done, from the time they
// took: holes first (up to the Warper's hole budget), then the re-shade, each ray at its
// measured cost. Without a time (infinite ms) every hole up to the hole budget is traced
// and every pixel whose predicted change counts is re-shaded.
struct WarpBudget {
  double ms = std::numeric_limits<double>::infinity();  // for the whole warp, from its start
  double hole_ns = 1000.0;     // a traced hole, as measured on the frames before
  double reshade_ns = 1000.0;  // a re-shaded pixel
  double finish_ms = 0.0;      // kept for what follows the rays (the fill, the upsampling)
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
  std::uint64_t reshade_candidates = 0;  // warped pixels whose predicted change counts
  std::uint64_t reshaded = 0;    // pixels shaded anew for the current camera (one a block at reshade_scale)
  int reshade_scale = 1;         // one re-shaded pixel a block of reshade_scale^2 candidates
  std::uint64_t reshade_upsampled = 0;  // candidates that took their block's change
  std::uint64_t reshade_left = 0;       // candidates the budget did not reach: as warped
  std::uint64_t detail_candidates = 0;  // warped pixels at edges and in fine detail whose change counts
  std::uint64_t detail_traced = 0;      // of those, traced again for the current camera
  std::uint64_t rehit_missed = 0; // of the re-shaded, where the ray misses the source's object: traced fully
  std::uint64_t shadows_traced = 0; // of those, re-hit away from the source's point: R's shadows traced too
  RayCounts rays;                // rays of the re-traced holes, the re-shade and O
  // Where the time went, ms: the source's cache (when a new source came), the splat, the
  // resolve with its cracks, O, the plan (holes listed, candidates ranked), the re-shade,
  // the holes' rays, the upsampling and fill.
  double prepare_ms = 0.0, splat_ms = 0.0, resolve_ms = 0.0, o_ms = 0.0, plan_ms = 0.0, reshade_ms = 0.0,
         holes_ms = 0.0, finish_ms = 0.0;
  double rays_ms = 0.0;  // of reshade_ms, the re-shade's and the detail's rays alone (what a ray costs)
};

class Warper {
 public:
  // `budget`: how many holes a frame may ray-trace; the rest are filled.
  Warper(const Scene& scene, int depth, std::size_t budget, WarpOptions options = {});

  // Warps `source`, the last exact frame of `gbuffer`'s camera (its composite, so that
  // O's shadows and reflections on R come along), to `camera`: an image of `out`'s size
  // where it has one (smaller, for a navigation scale), else the source's. O's own
  // pixels in it (`classes`) are left out: O is traced at the current camera instead (the
  // instance set `o`, at its current transforms) and composited by depth. Holes are
  // traced exactly up to the hole budget and what `spend` allows; re-shaded pixels take
  // R's shadows from the source's point (the G-buffer's R-visible lights) and test O's at
  // the new one. Writes the frame into `out`, unless the warp is refused
  // (WarpStats::refused): then `out` holds no frame.
  WarpStats warp(const GBuffer& gbuffer, const Image& source, std::span<const PixelClass> classes,
                 const InstanceSet& o, const Camera& camera, Image& out, const WarpBudget& spend = {});

  // What warp() first takes from a source (its points, objects, ranges), computed ahead:
  // while the view rests, so that the first frame of a move does not pay for it.
  void prepare(const GBuffer& gbuffer, const Image& source) {
    WarpStats ignored;
    prepare_source(gbuffer, source, ignored);
  }

  std::size_t budget() const { return budget_; }

 private:
  // What one warp call works on.
  struct Pass;
  // The stages of warp(), in order.
  void prepare_source(const GBuffer& g, const Image& source, WarpStats& st);
  void splat(Pass& p);
  void resolve(Pass& p);
  void trace_o(Pass& p);
  void list_holes();
  int choose_hole_scale(std::size_t rays, int w, int h);
  void rank_candidates(Pass& p);
  // The view's candidates within `rays`, then edges and detail with the rays left.
  void reshade_candidates(Pass& p, std::size_t rays, WarpStats& st);
  void trace_detail(Pass& p, std::size_t rays, WarpStats& st);
  void trace_holes(Pass& p, std::size_t traced, int scale, WarpStats& total);
  void fill(Pass& p);
  // The colour of target pixel q shaded anew (the re-hit on its source's object), or
  // nullopt where its material there does not depend on the view. Counts into `st`.
  std::optional<glm::vec3> reshaded_colour(Pass& p, std::size_t q, WarpStats& st) const;

  const Scene& scene_;
  Tracer full_;
  std::size_t budget_;
  WarpOptions options_;
  std::vector<std::uint8_t> object_view_dependent_;  // per object: any of its materials is
  std::vector<std::uint8_t> material_view_dependent_;
  std::vector<float> object_highlight_;  // per object: its materials' steepest highlight (weight x sqrt(exponent))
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
  // Per target pixel, what the warp made of it.
  enum class Target : std::uint8_t {
    Warped,       // a warped sample or a crack
    Hole,         // no sample: to trace, upsample or fill
    Traced,       // a hole traced exactly
    Object,       // O, traced at the current camera
    HoleBlock,    // a hole that took its block's traced colour
  };
  std::vector<Target> target_;
  // The candidates, ranked by buckets of a half octave of predicted change, most-changed
  // first: for the re-shade (the view's change) and to trace again (edges and detail).
  static constexpr int kChangeBuckets = 24;
  std::vector<std::uint32_t> ranked_;         // re-shade
  std::vector<std::uint32_t> ranked_detail_;  // trace again
  std::vector<std::uint8_t> edge_;            // per source pixel: 1 at an edge
  std::vector<std::uint32_t> reshade_reps_;             // the pixels re-shaded
  std::vector<std::uint32_t> reshade_block_;            // per block of the re-shade scale: its rep
  std::vector<glm::vec3> reshade_delta_;                // per rep (by its index): new colour less warped
  std::vector<std::uint32_t> in_order_;                 // what is traced, in the order of the image
  std::vector<std::uint8_t> near_traced_;               // per block of the re-shade scale: a traced one is in or next to it
  // The source's world positions and what the re-shade takes from its G-buffer, computed
  // once per source (a camera motion warps the same source many times).
  struct Points {
    std::vector<float> x, y, z;  // structure of arrays: the splat projects a row at a time
  } positions_;
  std::vector<std::uint16_t> objects_;  // the source's primary objects (GBuffer::kMiss: none)
  std::vector<std::uint16_t> visible_;  // and their R-visible lights (GBuffer::visible)
  // Whether source pixel p's 8 neighbours have its object and lights (away from R's
  // shadow edges, where a point nearby has the same R-shadows).
  bool shadow_uniform(std::uint32_t p) const;
  std::vector<float> parallax_;  // s / (d + s) of the first secondary segment (0: none; 1: it left the scene)
  std::vector<float> depth_;     // the source camera's view depth of each pixel's point
  // The range of the source's display values (8 bits, each channel) over blocks of 2^k
  // pixels, k = 1 .. kRangeLevels, and per block the largest channel's range over it and
  // its 8 neighbour blocks: what a reflection moved by up to 2^k pixels changes.
  static constexpr int kRangeLevels = 6;
  struct Range {
    std::uint8_t lo[3], hi[3];
  };
  std::vector<Range> ranges_[kRangeLevels + 1];        // [0] unused
  std::vector<std::uint8_t> halo_[kRangeLevels + 1];   // [0] unused
  // The change a pixel's colour may make over `radius` pixels around source pixel (x, y).
  float range_around(int x, int y, float radius) const;
  std::vector<float> object_mirror_;     // per object: its materials' largest secondary weight
  std::vector<std::uint8_t> bucket_;     // per target pixel: its candidate bucket (kNoBucket: none)
  std::vector<std::uint32_t> chunk_counts_;  // per chunk of rows and bucket: the ranking's counts
  // The colour of the source at the point target pixel (x, y) sees, near source pixel sp.
  glm::vec3 resampled(const Pass& p, int x, int y, std::uint32_t sp) const;
  // Which source they are of.
  // (a G-buffer precomputed again in place is another source where its state differs).
  const GBuffer* positions_of_ = nullptr;
  ViewState positions_state_;
  const Image* contrast_of_ = nullptr;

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
// The same of images already encoded (what a window shows).
double psnr(const Image8& image, const Image8& reference);

}  // namespace splitray
