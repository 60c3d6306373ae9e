#include "session.h"

#include <chrono>

#include <glm/gtc/matrix_transform.hpp>

#include "error.h"

namespace splitray {

namespace {

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

Session::Session(Scene& scene, int width, int height, int depth, RenderMode mode)
    : scene_(scene), width_(width), height_(height), depth_(depth), mode_(mode), camera_(scene.camera()) {
  if (mode == RenderMode::Split && depth > kMaxSplitDepth)
    throw Error("--mode split supports --depth up to " + std::to_string(kMaxSplitDepth) + "; use --mode full");
  Tracer check(scene, depth);  // validates the depth
  (void)check;
}

void Session::select(const std::vector<ObjectId>& objects) { selection_ = normalise_selection(scene_, objects); }

void Session::translate(const std::vector<ObjectId>& objects, const glm::vec3& by) {
  const glm::mat4 t = glm::translate(glm::mat4(1.0f), by);
  for (ObjectId id : objects) scene_.set_transform(id, t * scene_.transform(id));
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
}

void Session::apply(const ScriptFrame& f) {
  if (f.camera) set_camera(*f.camera);
  if (f.select) select(*f.select);
  if (f.translate) translate(f.translate->objects, f.translate->by);
  if (f.rotate) rotate(f.rotate->objects, f.rotate->axis, f.rotate->deg, f.rotate->pivot);
}

FrameStats Session::render() {
  FrameStats s;
  s.mode = mode_;
  if (mode_ == RenderMode::Full) {
    const auto t0 = std::chrono::steady_clock::now();
    full_image_ = Tracer(scene_, depth_).render(camera_, width_, height_, &s.full_rays);
    s.full_ms = ms_since(t0);
    return s;
  }
  // A G-buffer serves only the state it was computed for: camera, selection and R where
  // it was. Anything else needs a new precompute (a selection change: the paper's lag).
  if (!gbuffer_ || !gbuffer_->state.serves(scene_, camera_, width_, height_, depth_, selection_)) {
    if (frame_) frame_->detach();
    const auto t0 = std::chrono::steady_clock::now();
    gbuffer_ = precompute(scene_, camera_, width_, height_, depth_, selection_, &s.precompute_rays, std::move(gbuffer_));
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
  return s;
}

const Image& Session::image() const {
  if (mode_ == RenderMode::Full) return full_image_;
  if (!frame_) throw Error("no frame rendered yet");
  return frame_->image();
}

Image Session::debug_image() const {
  if (!frame_) throw Error("the debug view needs --mode split and a rendered frame");
  return frame_->debug_image();
}

}  // namespace splitray
