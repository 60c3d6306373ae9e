#include "interact_node/session.h"

#include <chrono>
#include <cmath>
#include <numeric>

#include <glm/gtc/matrix_transform.hpp>

#include "core/camera_motion.h"
#include "core/clock.h"
#include "core/error.h"
#include "interact_node/remote.h"

namespace splitray {

namespace {

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// Selections remembered as candidates, and the objects next to the selection hinted.
constexpr std::size_t kSelectionsRemembered = 3;
constexpr std::size_t kNeighboursHinted = 2;
// Frames the selection and O hold still before hints go out: a click is mostly followed
// by a drag, which would make the candidates computed meanwhile stale (they depend on
// O's transform) and their work and transfer a cost to the drag's frames.
constexpr int kStillFramesBeforeHints = 3;
// Embedded, with a budget: the camera has come to rest (and the exact frame is
// precomputed, over the budget) once it has held this long.
constexpr double kRestMs = 100.0;
// The camera's speed is taken over the frames of at least this long before.
constexpr double kVelocityWindowMs = 100.0;
constexpr double kMotionKeptMs = 1000.0;
// How far ahead the camera asked for is, in latencies of the link (asked_camera()).
constexpr double kAskAhead = 1.5;
// With a budget, a newer source replaces the one warped from only if its distance from
// the camera (CameraDistance::share) is at most this share of the one's.
constexpr double kAdoptShare = 0.75;
// Only a warp farther than this share of the rule's limits from its source measures how
// much of the view changes with the eye (reduced_trace_is_nearer): near its source a warp
// predicts little change anywhere.
constexpr double kCoarseDistanceShare = 1.0 / 30.0;

// The gap between two boxes (0 where they touch or overlap).
float gap(const Bounds& a, const Bounds& b) {
  const glm::vec3 d = glm::max(glm::vec3(0.0f), glm::max(a.lo - b.hi, b.lo - a.hi));
  return glm::length(d);
}

}  // namespace

const char* mode_name(RenderMode mode) {
  switch (mode) {
    case RenderMode::Split: return "split";
    case RenderMode::Full: return "full";
    case RenderMode::Warped: return "warped";
    case RenderMode::Refined: return "refined";
    case RenderMode::Coarse: return "coarse";
  }
  return "?";
}

Session::Session(Scene& scene, int width, int height, int depth, RenderMode mode, RemoteSource* remote)
    : scene_(scene), width_(width), height_(height), depth_(depth), mode_(mode), camera_(scene.camera()),
      remote_(remote), tracer_(scene, depth),  // validates the depth, the same for every mode
      camera_since_(std::chrono::steady_clock::now()) {}

void Session::set_camera(const Camera& camera) {
  if (camera != camera_) {
    changed_ = true;
    camera_since_ = std::chrono::steady_clock::now();
  }
  camera_ = camera;
}

std::vector<ObjectId> click_set(const Scene& scene, ObjectId id) {
  const Group* best = nullptr;
  for (const Group& g : scene.desc().groups)
    if (std::find(g.objects.begin(), g.objects.end(), id) != g.objects.end() &&
        (!best || g.objects.size() < best->objects.size()))
      best = &g;
  return best ? best->objects : std::vector<ObjectId>{id};
}

void Session::select(const std::vector<ObjectId>& objects) {
  // The image does not depend on O, but its next frame is the new O's split frame.
  std::vector<ObjectId> next = normalise_selection(scene_, objects);
  if (next == selection_) return;
  changed_ = true;
  ++scene_changes_;
  still_frames_ = 0;
  if (!selection_.empty()) {
    std::erase(history_, selection_);
    history_.push_front(selection_);
    if (history_.size() > kSelectionsRemembered) history_.pop_back();
  }
  selection_ = std::move(next);
}

void Session::hover(const std::vector<ObjectId>& objects) { hovered_ = normalise_selection(scene_, objects); }

std::vector<std::vector<ObjectId>> Session::candidates() const {
  std::vector<std::vector<ObjectId>> out;
  if (!hovered_.empty()) out.push_back(hovered_);
  out.insert(out.end(), history_.begin(), history_.end());
  if (selection_.empty()) return out;
  Bounds o;
  for (ObjectId id : selection_) o.add(scene_.world_bounds(id));
  std::vector<std::pair<float, ObjectId>> near;
  for (ObjectId id = 0; id < scene_.object_count(); ++id)
    if (!std::binary_search(selection_.begin(), selection_.end(), id))
      near.emplace_back(gap(o, scene_.world_bounds(id)), id);
  const std::size_t n = std::min(near.size(), kNeighboursHinted);
  std::partial_sort(near.begin(), near.begin() + static_cast<std::ptrdiff_t>(n), near.end());
  for (std::size_t i = 0; i < n; ++i) out.push_back(click_set(scene_, near[i].second));
  return out;
}

void Session::moved() {
  changed_ = true;
  ++scene_changes_;
  still_frames_ = 0;
}

void Session::send_hints() {
  // Not while O moves: a candidate needs O's transform where the user leaves it.
  if (remote_ && still_frames_ >= kStillFramesBeforeHints) remote_->hint(candidates());
}

void Session::translate(const std::vector<ObjectId>& objects, const glm::vec3& by) {
  const glm::mat4 t = glm::translate(glm::mat4(1.0f), by);
  for (ObjectId id : objects) scene_.set_transform(id, t * scene_.transform(id));
  if (!objects.empty() && by != glm::vec3(0.0f)) moved();
}

void Session::set_transforms(const std::vector<glm::mat4>& transforms) {
  if (transforms.size() != scene_.object_count())
    throw Error("a state of " + std::to_string(transforms.size()) + " transforms for a scene of " +
                std::to_string(scene_.object_count()) + " objects");
  for (ObjectId id = 0; id < transforms.size(); ++id)
    if (scene_.transform(id) != transforms[id]) {
      scene_.set_transform(id, transforms[id]);
      moved();
    }
}

void Session::rotate(const std::vector<ObjectId>& objects, const glm::vec3& axis, float deg,
                     const std::optional<glm::vec3>& pivot) {
  glm::vec3 p;
  if (pivot) {
    p = *pivot;
  } else {
    Bounds b;
    for (ObjectId id : objects) b.add(scene_.world_bounds(id));
    p = b.empty() ? glm::vec3(0.0f) : b.center();
  }
  const glm::mat4 r = glm::translate(glm::mat4(1.0f), p) * glm::rotate(glm::mat4(1.0f), glm::radians(deg), glm::normalize(axis)) *
                      glm::translate(glm::mat4(1.0f), -p);
  for (ObjectId id : objects) scene_.set_transform(id, r * scene_.transform(id));
  if (!objects.empty() && deg != 0.0f) moved();
}

void Session::apply(const ScriptFrame& f) {
  if (f.camera) set_camera(*f.camera);
  if (f.select) select(*f.select);
  if (f.hover) hover(*f.hover);
  if (f.translate) translate(f.translate->objects, f.translate->by);
  if (f.rotate) rotate(f.rotate->objects, f.rotate->axis, f.rotate->deg, f.rotate->pivot);
}

FrameStats Session::render_full(FrameStats s) {
  s.mode = RenderMode::Full;
  if (full_image_.width() != width_ || full_image_.height() != height_) full_image_ = Image(width_, height_);
  const auto t0 = std::chrono::steady_clock::now();
  Tracer(scene_, depth_).render(camera_, full_image_, &s.full_rays);
  s.full_ms = ms_since(t0);
  last_full_ = true;
  last_coarse_ = false;
  s.exact = true;
  s.chosen = budget_.on() ? "full trace (no budget for the reference)" : "full trace";
  return s;
}

void Session::set_warp_budget(double fraction) {
  warp_budget_ = std::clamp(fraction, 0.0, 1.0);
  warper_.reset();
}

Warper& Session::the_warper() {
  if (!warper_)
    warper_ = std::make_unique<Warper>(scene_, depth_,
                                       static_cast<std::size_t>(warp_budget_ * static_cast<double>(width_) * height_));
  return *warper_;
}

int Session::navigation_scale(bool moving) const {
  if (!budget_.on() || !moving) return 1;
  // A warp's work besides its rays, at the view's size, against the budget.
  const auto pixels = static_cast<std::size_t>(width_) * static_cast<std::size_t>(height_);
  return budget_.warp_fixed_ms(pixels) > kNavigationWarpShare * budget_.planned_ms() ? kNavigationScale : 1;
}

bool Session::warpable(const GBuffer& g) const {
  // The view's size, or a navigation G-buffer's.
  const bool size = (g.width() == width_ && g.height() == height_) ||
                    (g.width() == width_ / kNavigationScale && g.height() == height_ / kNavigationScale);
  return size && g.state.serves_another_camera(scene_, g.width(), g.height(), depth_, selection_);
}

std::optional<FrameStats> Session::render_warped(FrameStats& s, const char* why) {
  if (!frame_ || !gbuffer_ || frame_->gbuffer() != gbuffer_.get()) {
    s.warp_refused = "no exact frame to warp from";
    return std::nullopt;
  }
  if (!warpable(*gbuffer_)) {
    s.warp_refused = "the last exact frame is of another state (size, depth, selection or R)";
    return std::nullopt;
  }
  Warper& warper = the_warper();
  if (full_image_.width() != width_ || full_image_.height() != height_) full_image_ = Image(width_, height_);
  // At a navigation scale, into an image of that size, shown stretched; a navigation
  // G-buffer is warped at its own scale (into more pixels than it has, it would be holes).
  const int nav = gbuffer_->width() < width_ ? kNavigationScale : s.nav_scale;
  s.nav_scale = nav;
  Image& into = nav > 1 ? nav_image_ : full_image_;
  if (nav > 1 && (nav_image_.width() != width_ / nav || nav_image_.height() != height_ / nav))
    nav_image_ = Image(width_ / nav, height_ / nav);
  const std::size_t pixels = static_cast<std::size_t>(into.width()) * into.height();
  FrameStats w = s;
  const auto t0 = std::chrono::steady_clock::now();
  WarpBudget spend;
  double planned = 0.0;  // the frame's time as planned: so far, the warp's, the stretch
  if (budget_.on()) {
    const double stretch = nav > 1 ? budget_.upsample_ms(static_cast<std::size_t>(width_) * height_) : 0.0;
    spend = budget_.warp_budget(budget_.planned_ms() - frame_elapsed_ms() - stretch);
    // Its rays take the time left; the rest of it is not less than it is measured to be.
    planned = frame_elapsed_ms() + std::max(spend.ms, budget_.warp_fixed_ms(pixels)) + stretch;
  }
  w.warp = warper.warp(*gbuffer_, frame_->image(), frame_->classes(), frame_->o_set(), camera_, into, spend);
  if (!w.warp.refused && nav > 1) {
    const auto u0 = std::chrono::steady_clock::now();
    upsample_bilinear(nav_image_, full_image_);
    budget_.upsampled(ms_since(u0), static_cast<std::size_t>(width_) * height_);
  }
  w.warp_ms = ms_since(t0);
  if (budget_.on() && !w.warp.refused) {
    budget_.warped(w.warp, pixels);
    // Near its source a warp predicts little change anywhere: only a farther one says
    // how much of the view changes with the eye.
    if (w.warp.distance.share() > kCoarseDistanceShare)
      warp_left_share_ = static_cast<double>(w.warp.reshade_left) / static_cast<double>(pixels);
  }
  if (w.warp.refused) {
    // full_image_ holds no frame now: the caller traces one.
    s.warp_refused = w.warp.refused;
    s.warp = w.warp;
    return std::nullopt;
  }
  w.mode = RenderMode::Warped;
  w.warp_why = why;
  w.warp_source = gbuffer_->state.camera;
  w.frames_since_precompute = frames_since_precompute_;
  if (budget_.on()) {
    w.chosen = nav > 1 ? "warp at the navigation scale" : "warp";
    w.predicted_ms = planned;
  }
  last_full_ = true;
  last_coarse_ = false;
  return w;
}

bool Session::coarse_rather_than_warp(FrameStats& s) const {
  if (!budget_.on() || !moving_ || !(warp_left_share_ > 0.0) || !gbuffer_ || !warpable(*gbuffer_)) return false;
  const double share = camera_distance(scene_, gbuffer_->state.camera, camera_).share();
  if (share <= kCoarseDistanceShare) return false;
  const int scale = budget_.coarse_scale(width_, height_, budget_.planned_ms() - frame_elapsed_ms());
  const double block_deg = scale * static_cast<double>(camera_.fov_deg) / height_;
  if (!reduced_trace_is_nearer(warp_left_share_, share * kMaxWarpTurnDeg, block_deg)) return false;
  s.warp_refused = "a warp would leave too much of its predicted change as it was: a reduced-resolution trace is nearer";
  return true;
}

bool Session::nearer_source(const GBuffer& candidate) const {
  if (!gbuffer_ || !warpable(*gbuffer_)) return true;
  // The nearer of the two to the current camera; the newer where they are as near. With
  // a frame budget, only one that is clearly nearer: taking a source in costs its frame
  // the rays of its preparation.
  const double candidate_share = camera_distance(scene_, candidate.state.camera, camera_).share(),
               share = camera_distance(scene_, gbuffer_->state.camera, camera_).share();
  return budget_.on() ? candidate_share <= kAdoptShare * share : candidate_share <= share;
}

void Session::adopt(const RemoteFrame& f) {
  gbuffer_ = f.gbuffer;
  source_ = f.via;
  frames_since_precompute_ = 0;
  if (frame_)
    frame_->reset(gbuffer_);
  else
    frame_ = std::make_unique<SplitFrame>(scene_, gbuffer_);
}

FrameStats Session::reject_received(const Error& e, FrameStats s) {
  // A received frame that the scene contradicts: dropped, and this frame traced here.
  remote_->reject_current(e.what());
  gbuffer_.reset();
  frame_->detach();
  return render_full(s);
}

void Session::set_exposure(float ev) {
  exposure_ = std::exp2(ev);
  const bool have_frame = last_coarse_ ? true
                         : (mode_ == RenderMode::Full || last_full_) ? full_image_.width() > 0
                                                                      : frame_ != nullptr;
  if (have_frame) present();
}

FrameStats Session::render() {
  scene_.set_eye(camera_.eye);  // headlights follow the camera
  frame_start_ = std::chrono::steady_clock::now();
  motion_.emplace_back(frame_start_, camera_);
  while (motion_.size() > 2 && std::chrono::duration<double, std::milli>(frame_start_ - motion_.front().first).count() >
                                   kMotionKeptMs)
    motion_.pop_front();
  // At rest on an exact frame, with a budget: what a warp takes from it is made ready now,
  // so that the first frame of the next move does not pay for it.
  if (!changed_ && last_exact_ && budget_.on() && frame_ && gbuffer_ && frame_->gbuffer() == gbuffer_.get() &&
      !last_coarse_ && warpable(*gbuffer_)) {
    the_warper().prepare(*gbuffer_, frame_->image());
  }
  if (!changed_ && last_exact_ && max_spp_ > 1) {
    FrameStats s = refine();
    ++still_frames_;
    return s;
  }
  moving_ = !motion_.empty() && motion_.size() >= 2 && motion_[motion_.size() - 2].second != camera_;
  changed_ = false;
  if (remote_) remote_->end_rest();
  passes_ = Accumulation();
  pass_tiles_done_ = 0;
  FrameStats s = render_frame();
  ++still_frames_;
  last_exact_ = s.exact;
  present();
  return s;
}

FrameStats Session::refine() {
  FrameStats s;
  s.mode = RenderMode::Refined;
  s.source = source_;
  if (passes_.passes() == 0) passes_.reset(frame_image());
  if (passes_.passes() >= max_spp_) {
    s.spp = passes_.passes();
    s.refined_fully = true;
    if (remote_) remote_->poll(std::chrono::milliseconds(0));  // the link lives on while the view rests
    return s;
  }
  if (remote_) {
    remote_->set_state(camera_, width_, height_, depth_, selection_);
    send_hints();
    remote_->poll(std::chrono::milliseconds(0));
    if (remote_->connected()) {
      // The precompute node is idle while the view rests: the passes are its work. Taken
      // in sample order, so the mean is the same bits as passes traced here.
      remote_->rest(static_cast<std::uint32_t>(max_spp_));
      while (const Image* p = remote_->pass(static_cast<std::uint32_t>(passes_.passes()))) passes_.add(*p);
      s.source = remote_->link_kind();
      s.spp = passes_.passes();
      present();
      return s;
    }
  }
  if (pass_.width() != width_ || pass_.height() != height_) pass_ = Image(width_, height_);
  const auto t0 = std::chrono::steady_clock::now();
  const auto sample = static_cast<std::uint32_t>(passes_.passes());
  if (budget_.on()) {
    // Within the budget, tiles of the pass a frame at a time, so that input is answered
    // while the view refines; the pass counts once its last tile is traced.
    const std::size_t total = tile_count(width_, height_);
    const std::size_t n = std::min(total - pass_tiles_done_,
                                   std::max<std::size_t>(1, budget_.tiles_that_fit(budget_.planned_ms() - frame_elapsed_ms())));
    std::vector<std::uint32_t> tiles(n);
    std::iota(tiles.begin(), tiles.end(), static_cast<std::uint32_t>(pass_tiles_done_));
    tracer_.render_tiles(camera_, pass_, tiles, &s.full_rays, sample);
    pass_tiles_done_ += n;
    s.full_ms = ms_since(t0);
    budget_.traced(s.full_ms, n * kTileSize * kTileSize);
    s.chosen = "refinement pass, tiles within the budget";
    s.refine_tiles_left = total - pass_tiles_done_;
    if (pass_tiles_done_ < total) {
      s.spp = passes_.passes();
      return s;
    }
    pass_tiles_done_ = 0;
  } else {
    tracer_.render(camera_, pass_, &s.full_rays, sample);
    s.full_ms = ms_since(t0);
  }
  passes_.add(pass_);
  s.spp = passes_.passes();
  present();
  return s;
}

void Session::present() {
  if (passes_.passes() <= 1 && exposure_ == 1.0f) return;
  const Image& from = passes_.passes() > 1 ? passes_.mean() : frame_image();
  shown_ = from;
  if (exposure_ != 1.0f)
    for (glm::vec3& p : shown_.pixels()) p *= exposure_;
}

FrameStats Session::render_frame() {
  FrameStats s;
  s.mode = mode_;
  s.budget_ms = budget_.ms();
  if (mode_ == RenderMode::Full) return render_full(s);
  ++frames_since_precompute_;
  return remote_ ? render_remote(s) : render_embedded(s);
}

double Session::frame_elapsed_ms() const { return ms_since(frame_start_); }

Camera Session::asked_camera(FrameStats& s) const {
  // Only frames in real time (a budget) say how fast the camera moves.
  if (!predict_ || !budget_.on() || motion_.size() < 2) return camera_;
  const auto& [now, current] = motion_.back();
  if (current == motion_[motion_.size() - 2].second) return camera_;  // it stopped
  // The newest frame at least kVelocityWindowMs before this one (else the oldest kept).
  const auto* from = &motion_.front();
  for (const auto& m : motion_)
    if (std::chrono::duration<double, std::milli>(now - m.first).count() >= kVelocityWindowMs) from = &m;
  const double span = std::chrono::duration<double, std::milli>(now - from->first).count();
  if (!(span > 0.0) || from->second == current || from->second.screen != current.screen) return camera_;
  // The G-buffer asked for now arrives after the link's latency L, and the next after
  // about another L (the precompute node works on the newest state, one after another):
  // asked for the middle of the time it is the newest, 1.5 L ahead.
  const auto pixels = static_cast<std::size_t>(width_ / s.nav_scale) * static_cast<std::size_t>(height_ / s.nav_scale);
  const double ahead = kAskAhead * remote_->latency_ms(pixels);
  if (!(ahead > 0.0)) return camera_;
  Camera ask = camera_at(from->second, 0.0, current, span, span + ahead);
  if (!camera_problem(ask).empty()) return camera_;
  s.asked = ask;
  s.ask_ahead_ms = ahead;
  return ask;
}

FrameStats Session::render_remote(FrameStats s) {
  // While the camera moves, a navigation G-buffer (at the navigation scale) is asked for;
  // once it holds, the view's, for the exact frame.
  s.nav_scale = navigation_scale(moving_);
  const auto link_start = std::chrono::steady_clock::now();
  remote_->set_state(asked_camera(s), width_ / s.nav_scale, height_ / s.nav_scale, depth_, selection_, moving_);
  send_hints();
  remote_->poll(std::chrono::milliseconds(0));
  s.link_ms = ms_since(link_start);
  const RemoteFrame* f = remote_->current();
  if (f && f->gbuffer->state.serves(scene_, camera_, width_, height_, depth_, selection_)) {
    if (f->gbuffer != gbuffer_) adopt(*f);
    s.source = f->via;
    s.candidate = f->candidate;
    s.frame_age_ms = f->compute_ms + (static_cast<double>(now_ns()) - static_cast<double>(f->sent_ns)) / 1e6;
    const auto t0 = std::chrono::steady_clock::now();
    try {
      s.update = frame_->update();
    } catch (const Error& e) {
      return reject_received(e, s);
    }
    s.update_ms = ms_since(t0);
    s.o_coverage = static_cast<double>(s.update.o_pixels) / static_cast<double>(gbuffer_->pixels());
    // A frame read in place must still be intact after use; else this one is traced here.
    if (!remote_->still_valid(*f)) return render_full(s);
    last_full_ = false;
    last_coarse_ = false;
    s.exact = true;
    if (budget_.on()) s.chosen = "split (exact)";
    return s;
  }
  // Not yet the precompute node's frame for this camera: the nearest G-buffer of another
  // camera is warped, its exact frame there made first. The one in use is replaced by a
  // newer one (the current state's, for a camera asked ahead, or the newest earlier
  // state's) only if that is at least as near the current camera (not where it came back).
  for (const RemoteFrame* e : {f, remote_->newest_earlier()}) {
    if (!e || e->gbuffer == gbuffer_ || !warpable(*e->gbuffer) || !nearer_source(*e->gbuffer))
      continue;
    const auto adopt_start = std::chrono::steady_clock::now();
    adopt(*e);
    try {
      frame_->update();
    } catch (const Error& err) {
      return reject_received(err, s);
    }
    s.adopt_ms += ms_since(adopt_start);
  }
  if (coarse_rather_than_warp(s)) return render_coarse(s);
  if (auto w = render_warped(s, "the precompute node's frame for this camera has not arrived")) {
    w->source = source_;
    return *w;
  }
  return budget_.on() ? render_coarse(s) : render_full(s);
}

FrameStats Session::render_split(FrameStats s, bool precompute_first) {
  if (precompute_first) {
    frames_since_precompute_ = 0;
    if (frame_) frame_->detach();
    gbuffer_.reset();
    const auto t0 = std::chrono::steady_clock::now();
    own_ = precompute(scene_, camera_, width_, height_, depth_, selection_, &s.precompute_rays, std::move(own_));
    gbuffer_ = own_;
    if (frame_)
      frame_->reset(gbuffer_);
    else
      frame_ = std::make_unique<SplitFrame>(scene_, gbuffer_);
    s.precompute_ms = ms_since(t0);
    s.precomputed = true;
  }
  const auto t0 = std::chrono::steady_clock::now();
  s.update = frame_->update();
  s.update_ms = ms_since(t0);
  s.o_coverage = static_cast<double>(s.update.o_pixels) / static_cast<double>(gbuffer_->pixels());
  last_full_ = false;
  last_coarse_ = false;
  s.exact = true;
  if (budget_.on()) s.chosen = precompute_first ? "precompute and split (exact: the camera rests)" : "split (exact)";
  return s;
}

FrameStats Session::render_embedded(FrameStats s) {
  // A G-buffer serves only the state it was computed for: camera, selection and R where
  // it was. Anything else needs a new precompute (a selection change: the paper's lag).
  if (gbuffer_ && gbuffer_->state.serves(scene_, camera_, width_, height_, depth_, selection_))
    return render_split(s, false);
  if (budget_.on()) {
    // While the camera moves, what fits the budget: a warp of the last exact frame, else
    // a reduced-resolution trace; once it rests, the exact frame (over the budget: the
    // precompute is a full trace's time, taken when nothing moves).
    if (ms_since(camera_since_) >= kRestMs) return render_split(s, true);
    s.nav_scale = navigation_scale(true);
    if (coarse_rather_than_warp(s)) return render_coarse(s);
    if (auto w = render_warped(s, "the camera moves: between precomputes (frame budget)")) return *w;
    return render_coarse(s);
  }
  if (frames_since_precompute_ < frames_per_precompute_)
    if (auto w = render_warped(s, "between precomputes (frames per precompute)")) return *w;
  return render_split(s, true);
}

FrameStats Session::render_coarse(FrameStats s) {
  s.mode = RenderMode::Coarse;
  if (!coarse_) coarse_ = std::make_unique<CoarseTrace>(tracer_);
  const double left = budget_.planned_ms() - frame_elapsed_ms();
  const auto t0 = std::chrono::steady_clock::now();
  const bool same = coarse_->started() && coarse_->camera() == camera_ && coarse_->image().width() == width_ &&
                    coarse_->image().height() == height_ && coarse_changes_ == scene_changes_ && last_coarse_;
  if (same && !coarse_->complete()) {
    // The camera and the scene held: the next tiles at the full resolution.
    const std::size_t tiles = std::max<std::size_t>(1, budget_.tiles_that_fit(left));
    s.predicted_ms = frame_elapsed_ms() + budget_.coarse_ms(kTileSize, kTileSize, 1) * static_cast<double>(tiles);
    coarse_->refine(tiles, &s.full_rays);
    s.coarse_ms = ms_since(t0);
    budget_.traced(s.coarse_ms, tiles * kTileSize * kTileSize);
    s.chosen = "refine the reduced-resolution trace at the full resolution";
  } else if (!same) {
    const int scale = budget_.coarse_scale(width_, height_, left);
    s.predicted_ms = frame_elapsed_ms() + budget_.coarse_ms(width_, height_, scale);
    coarse_->start(camera_, width_, height_, scale, &s.full_rays);
    coarse_changes_ = scene_changes_;
    s.coarse_ms = ms_since(t0);
    const std::size_t traced = static_cast<std::size_t>((width_ + scale - 1) / scale) * ((height_ + scale - 1) / scale);
    budget_.traced(s.coarse_ms, traced, coarse_->upsample_ms(), scale > 1 ? static_cast<std::size_t>(width_) * height_ : 0);
    s.chosen = scale == 1 ? "full trace (it fits)" : "reduced-resolution trace (no warp)";
  }
  s.coarse_scale = coarse_->complete() ? 1 : coarse_->scale();
  s.coarse_tiles_left = coarse_->tiles_left();
  s.full_ms = s.coarse_ms;
  last_full_ = false;
  last_coarse_ = true;
  if (coarse_->complete()) {
    // Every tile at the full resolution: the full trace of this state, exact.
    s.mode = RenderMode::Full;
    s.exact = true;
  }
  return s;
}

const Image& Session::frame_image() const {
  if (last_coarse_) return coarse_->image();
  if (mode_ == RenderMode::Full || last_full_) return full_image_;
  if (!frame_) throw Error("no frame rendered yet");
  return frame_->image();
}

const Image& Session::image() const {
  if (passes_.passes() > 1 || exposure_ != 1.0f) return shown_;
  return frame_image();
}

Image Session::debug_image() const {
  if (!frame_) throw Error("the debug view needs --mode split and a rendered frame");
  return frame_->debug_image();
}

}  // namespace splitray
