// The interaction loop: the view state (camera, selection, transforms) and the frame
// rendered for it, by the paper's split path or by a full trace. Headless scripts drive
// it; the window will too.
#pragma once

#include <deque>
#include <memory>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/precompute.h"
#include "interact_node/script.h"
#include "core/split_update.h"
#include "core/tracer.h"
#include "core/warp.h"
#include "protocol/transport.h"

namespace splitray {

// Warped and Refined: only ever a frame's, never a session's. A refined frame adds one
// sample pass (a full trace of sub-pixel sample k) to the frames shown while nothing changes.
enum class RenderMode { Split, Full, Warped, Refined };
// "split", "full", "warped", "refined": as stats.json and the overlay say it.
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
  int frames_since_precompute = 0;  // warped, embedded: the source's age in frames
  std::string warp_why;       // warped: why this frame is not exact
  std::string warp_refused;   // where a warp was considered and not done: why (docs/warping.md)
  Camera warp_source;         // warped: the camera of the G-buffer warped from (how far: warp.distance)
  bool candidate = false;     // split: R came from a speculative precompute (frame_age_ms: its age)
  WarpStats warp;
  UpdateStats update;
  RayCounts precompute_rays, full_rays;
};

class RemoteSource;
struct RemoteFrame;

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

  void set_camera(const Camera& camera);
  const Camera& camera() const { return camera_; }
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
