// The interaction loop: the view state (camera, selection, transforms) and the frame
// rendered for it, by the paper's split path or by a full trace. Headless scripts drive
// it; the window will too.
#pragma once

#include <deque>
#include <memory>
#include <string>
#include <vector>

#include "core/coarse_trace.h"
#include "core/error.h"
#include "core/precompute.h"
#include "interact_node/script.h"
#include "core/split_update.h"
#include "core/tracer.h"
#include "core/warp.h"
#include "interact_node/frame_budget.h"
#include "protocol/transport.h"

namespace splitray {

// Warped, Refined and Coarse: only ever a frame's, never a session's. A refined frame adds
// one sample pass (a full trace of sub-pixel sample k) to the frames shown while nothing
// changes; a coarse one is a full trace at a reduced resolution, or of it refined in
// tiles (once every tile is, the frame is a full trace: mode Full).
enum class RenderMode { Split, Full, Warped, Refined, Coarse };
// "split", "full", "warped", "refined", "coarse": as stats.json and the overlay say it.
const char* mode_name(RenderMode mode);

struct FrameStats {
  RenderMode mode = RenderMode::Split;  // what rendered this frame
  protocol::Transport source = protocol::Transport::Self;  // where R came from
  double frame_age_ms = 0.0;            // from a precompute node: its compute_ms and since it was sent
  bool precomputed = false;   // split: this frame needed a new precompute
  double precompute_ms = 0.0; // split, when precomputed
  double update_ms = 0.0;     // split: trace O, test R's rays against O, merge, composite (one pass)
  double full_ms = 0.0;       // full
  double o_coverage = 0.0;    // split: fraction of pixels where O is in front
  double warp_ms = 0.0;       // warped: the warp with its holes and O
  int spp = 1;                // samples a pixel in the image shown (refined: after this pass)
  bool refined_fully = false; // refined: already at the most samples; nothing was traced
  std::size_t refine_tiles_left = 0;  // refined within a budget: tiles of the pass not yet traced
  int frames_since_precompute = 0;  // warped, embedded: the source's age in frames
  std::string warp_why;       // warped: why this frame is not exact
  std::string warp_refused;   // where a warp was considered and not done: why (docs/warping.md)
  Camera warp_source;         // warped: the camera of the G-buffer warped from (how far: warp.distance)
  bool candidate = false;     // split: R came from a speculative precompute (frame_age_ms: its age)
  bool exact = false;         // the frame equals the full trace of its state (split, full)
  // With a frame budget: its time, what the frame chose and why, and the time predicted.
  double budget_ms = 0.0;
  std::string chosen;
  double predicted_ms = 0.0;
  int nav_scale = 1;                // warped at 1/nav_scale of the view's size, shown stretched (while moving)
  int coarse_scale = 0;             // coarse: one ray a block of scale^2 pixels (1: refined to full resolution)
  std::size_t coarse_tiles_left = 0; // coarse: tiles still at the reduced resolution
  double coarse_ms = 0.0;           // coarse: the trace or refinement
  // With a precompute node, while the camera moves: the camera asked for (where this one
  // is predicted to be when the G-buffer arrives) and how far ahead.
  std::optional<Camera> asked;
  double ask_ahead_ms = 0.0;
  double link_ms = 0.0;   // with a precompute node: the state sent, what arrived read (and decoded)
  double adopt_ms = 0.0;  // a newer G-buffer taken in to warp from: its exact frame made
  WarpStats warp;
  UpdateStats update;
  RayCounts precompute_rays, full_rays;
};

class RemoteSource;
struct RemoteFrame;

// While the camera moves, with a frame budget that a warp at the view's size would use
// more than kNavigationWarpShare of (besides its rays): warps at 1/kNavigationScale of
// the view's size, from a navigation G-buffer of that size, shown stretched
// (docs/warping.md, "Navigation scale").
inline constexpr int kNavigationScale = 2;
inline constexpr double kNavigationWarpShare = 0.75;

// What a click on `id` selects: the smallest group containing it, or `id` alone.
std::vector<ObjectId> click_set(const Scene& scene, ObjectId id);

class Session {
 public:
  // With `remote`, split mode takes R's G-buffers from a precompute node; until one for
  // the current state has arrived, frames are traced fully here (never waiting for it).
  Session(Scene& scene, int width, int height, int depth, RenderMode mode, RemoteSource* remote = nullptr);

  // Split mode: while the camera moves, frames between precomputes are the last exact
  // frame warped to the current camera. Embedded, a precompute happens at most every
  // `frames` frames (1: every camera change precomputes, nothing is warped); with a
  // precompute node, frames are warped until its frame for the new camera arrives.
  void set_frames_per_precompute(int frames) { frames_per_precompute_ = std::max(1, frames); }
  // How many holes a warped frame may ray-trace, as a fraction of its pixels.
  void set_warp_budget(double fraction);
  // Progressive refinement: once a frame is exact and nothing changes, each render() adds
  // a pass of the next sub-pixel sample until `samples` a pixel (1: never refine). Only the
  // image shown accumulates; the split path's frames stay one sample, exact.
  void set_max_spp(int samples) { max_spp_ = std::max(1, samples); }
  // The image shown is scaled by 2^ev (linear): exposure, after everything else.
  void set_exposure(float ev);
  // A frame budget of `ms` (0: none): frames that cannot be exact choose what fits
  // (frame_budget.h); with a precompute node, while the camera moves, the camera asked for
  // is where it will be when the G-buffer arrives (unless `predict` is off).
  void set_frame_budget(double ms) { budget_ = FrameBudget(ms); }
  void set_predict(bool predict) { predict_ = predict; }
  // What each frame spends besides rendering (presenting it), taken off the budget's plan.
  void set_present_ms(double ms) { budget_.set_other_ms(ms); }
  const FrameBudget& frame_budget() const { return budget_; }

  void set_camera(const Camera& camera);
  const Camera& camera() const { return camera_; }
  const Scene& scene() const { return scene_; }
  // O: every object given (duplicates allowed); empty releases all.
  void select(const std::vector<ObjectId>& objects);
  const std::vector<ObjectId>& selection() const { return selection_; }
  // What a click would select now (the object under the pointer, with its group); empty
  // when the pointer is on nothing. With a precompute node, the first of the selections
  // hinted as likely next (candidates()).
  void hover(const std::vector<ObjectId>& objects);
  // The selections likely next, newest first: the hovered one, the last few selections,
  // the objects next to the selection (each with its smallest group).
  std::vector<std::vector<ObjectId>> candidates() const;
  void translate(const std::vector<ObjectId>& objects, const glm::vec3& by);
  // Every object's transform, by id (a projection wall's broadcast state).
  void set_transforms(const std::vector<glm::mat4>& transforms);
  // About `pivot`, or the centre of the objects' bounds.
  void rotate(const std::vector<ObjectId>& objects, const glm::vec3& axis, float deg,
              const std::optional<glm::vec3>& pivot);
  void apply(const ScriptFrame& frame);

  FrameStats render();
  // The image to show: the last frame, or the mean of the refinement passes, exposed.
  const Image& image() const;
  // The G-buffer in use and the figure 3a view (split mode, after a render).
  const GBuffer* gbuffer() const { return gbuffer_.get(); }
  Image debug_image() const;

 private:
  Scene& scene_;
  int width_, height_, depth_;
  RenderMode mode_;
  Camera camera_;
  std::vector<ObjectId> selection_;
  std::vector<ObjectId> hovered_;
  std::deque<std::vector<ObjectId>> history_;  // earlier selections, newest first
  int still_frames_ = 0;                       // frames rendered since the selection changed or O moved
  RemoteSource* remote_;
  std::shared_ptr<GBuffer> own_;              // the embedded precompute's G-buffer
  std::shared_ptr<const GBuffer> gbuffer_;    // the one in use (own_ or a received one)
  std::unique_ptr<SplitFrame> frame_;
  Image full_image_;
  bool last_full_ = false;  // the last frame was a full trace (or a warp, into full_image_)
  int frames_per_precompute_ = 1;
  int frames_since_precompute_ = 0;
  protocol::Transport source_ = protocol::Transport::Self;  // where the G-buffer in use came from
  double warp_budget_ = 0.03;
  std::unique_ptr<Warper> warper_;
  int max_spp_ = 1;
  float exposure_ = 1.0f;      // 2^ev
  bool changed_ = true;        // the state changed since the last frame
  bool last_exact_ = false;    // the last frame equals a full trace of sample 0
  Accumulation passes_;        // the refinement so far (empty: none)
  Image pass_, shown_;         // a refinement pass; the image shown when it is not a frame's own
  std::size_t pass_tiles_done_ = 0;  // with a budget: pass_'s tiles traced so far, in tile order
  Tracer tracer_;              // the whole scene's, at the depth
  FrameBudget budget_;
  bool predict_ = true;
  std::chrono::steady_clock::time_point frame_start_;
  // The cameras of the frames of the last second, newest last: how the camera moves.
  std::deque<std::pair<std::chrono::steady_clock::time_point, Camera>> motion_;
  std::chrono::steady_clock::time_point camera_since_;  // when the camera became the current one
  std::uint64_t scene_changes_ = 0;  // selections made and objects moved: what a coarse image is of
  std::unique_ptr<CoarseTrace> coarse_;
  std::uint64_t coarse_changes_ = 0;  // scene_changes_ when coarse_ was started
  bool last_coarse_ = false;          // the last frame is coarse_'s image
  bool moving_ = false;               // the camera changed since the frame before
  double warp_left_share_ = 0.0;      // the last far warp's candidates not re-shaded, a share of its pixels
  // Whether this frame, while the camera moves, is predicted nearer the full trace as a
  // reduced-resolution trace than as a warp; says why in `s`.
  bool coarse_rather_than_warp(FrameStats& s) const;
  Image nav_image_;                   // a warp at the navigation scale
  // kNavigationScale while the camera is `moving` and a warp at the view's size would not
  // leave rays in the budget; else 1.
  int navigation_scale(bool moving) const;
  Warper& the_warper();  // made the first time it is wanted
  // Whether `g` may be warped to the current camera: the state but for the camera, the
  // view's size or a navigation G-buffer's.
  bool warpable(const GBuffer& g) const;

  FrameStats render_frame();
  // An object moved: the frame changes, and O is not still.
  void moved();
  // Tells the precompute node the candidates, once the selection and O have held still.
  void send_hints();
  FrameStats refine();
  // The last frame's own image (one sample), as the split path or the full trace left it.
  const Image& frame_image() const;
  // Sets shown_ from `image` where exposure or refinement make it differ from the frame's.
  void present();
  FrameStats render_full(FrameStats s);
  FrameStats render_remote(FrameStats s);
  FrameStats render_embedded(FrameStats s);
  // With a budget: a reduced-resolution full trace that fits, or the next tiles of the
  // last one's refinement where the camera and scene held.
  FrameStats render_coarse(FrameStats s);
  // The exact split frame of gbuffer_, precomputing it first (embedded) where `precompute`.
  FrameStats render_split(FrameStats s, bool precompute);
  double frame_elapsed_ms() const;
  // The camera to ask the precompute node for: where the camera will be when its
  // G-buffer arrives, while it moves in real time; else the camera.
  Camera asked_camera(FrameStats& s) const;
  // Takes a G-buffer received from the precompute node into use.
  void adopt(const RemoteFrame& frame);
  FrameStats reject_received(const Error& e, FrameStats s);
  // Warps the last exact frame if it may serve the current state but for the camera and
  // the warp rule allows it; else says in s.warp_refused why not. `why`: why a warp at all.
  std::optional<FrameStats> render_warped(FrameStats& s, const char* why);
  // Whether `candidate` is a nearer source to warp from than the G-buffer in use.
  bool nearer_source(const GBuffer& candidate) const;
};

}  // namespace splitray
