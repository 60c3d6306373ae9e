#include "interact_node/controls.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <glm/gtc/matrix_transform.hpp>

#include "core/camera.h"
#include "core/error.h"
#include "core/precompute.h"
#include "core/query.h"

namespace splitray {

const char* window_controls_help() {
  return R"(window controls:
  left click             select the object under the cursor (with its smallest group,
                         e.g. door + door_handle); on nothing: release all
  shift + left click     add the object (and its group) to the selection
  left drag              on a selected object: move the selection in the view plane
  right drag, ctrl+left  on an object: rotate the selection about its bounds centre
  wheel                  on a selected object (or while dragging it): move it along the
                         view axis; elsewhere: dolly the camera
  middle drag, alt+left  orbit the camera about its target
  W A S D, Q E           fly: forward, left, back, right, down, up
  p                      save the exact frame as frame_NNNN.exr and .png (in --out, or here)
  g                      save the G-buffer as gbuffer_NNNN.exr (split mode)
  h                      print these controls (and show them in the window)
  Esc                    quit
)";
}

Controls::Controls(const Scene& scene, Session& session, int width, int height)
    : scene_(scene), session_(&session), width_(width), height_(height) {}

void Controls::set_session(Session& session, int width, int height) {
  session_ = &session;
  width_ = width;
  height_ = height;
  grab_ = Grab::None;
}

std::optional<Controls::Hit> Controls::trace(glm::vec2 pos) const {
  const int x = static_cast<int>(std::floor(pos.x)), y = static_cast<int>(std::floor(pos.y));
  if (x < 0 || y < 0 || x >= width_ || y >= height_) return std::nullopt;
  const Ray ray = CameraRays(session_->camera(), width_, height_).primary(x, y);
  const std::optional<splitray::Hit> h = intersect(scene_.all().handle(), ray);
  if (!h) return std::nullopt;
  return Hit{h->object, ray.org + h->t * ray.dir};
}

std::optional<ObjectId> Controls::pick(glm::vec2 pos) const {
  const auto h = trace(pos);
  if (!h) return std::nullopt;
  return h->object;
}

std::vector<ObjectId> Controls::pick_set(ObjectId id) const { return click_set(scene_, id); }

bool Controls::selected(ObjectId id) const {
  const auto& s = session_->selection();
  return std::find(s.begin(), s.end(), id) != s.end();
}

float Controls::pixel_size(float depth) const {
  return 2.0f * depth * std::tan(glm::radians(session_->camera().fov_deg) * 0.5f) /
         static_cast<float>(height_);
}

WindowAction Controls::handle(const InputEvent& e) {
  switch (e.kind) {
    case InputEvent::Kind::Press:
      press(e);
      return WindowAction::None;
    case InputEvent::Kind::Release:
      // A click (no drag) on an object of a larger selection selects its set alone.
      if (click_set_ && !dragged_ && *click_set_ != session_->selection()) select(*click_set_);
      click_set_.reset();
      grab_ = Grab::None;
      return WindowAction::None;
    case InputEvent::Kind::Move:
      move(e.pos);
      return WindowAction::None;
    case InputEvent::Kind::Scroll:
      wheel(e);
      return WindowAction::None;
    case InputEvent::Kind::Key:
      return key(e);
  }
  return WindowAction::None;
}

void Controls::press(const InputEvent& e) {
  last_ = e.pos;
  dragged_ = false;
  click_set_.reset();
  if (e.button == MouseButton::Middle || (e.button == MouseButton::Left && e.mods.alt)) {
    grab_ = Grab::Orbit;
    return;
  }
  const bool rotate = e.button == MouseButton::Right || e.mods.ctrl;
  const auto hit = trace(e.pos);
  if (!hit) {
    // A plain left click on nothing releases all; shift or the right button keep it.
    if (!rotate && !e.mods.shift && !session_->selection().empty()) select({});
    grab_ = Grab::None;
    return;
  }
  const std::vector<ObjectId> set = pick_set(hit->object);
  if (e.mods.shift) {
    std::vector<ObjectId> ids = session_->selection();
    const bool all_in = std::all_of(set.begin(), set.end(), [&](ObjectId id) { return selected(id); });
    if (!all_in) {
      ids.insert(ids.end(), set.begin(), set.end());
      select(ids);
    }
  } else if (!selected(hit->object)) {
    select(set);
  } else if (!rotate) {
    click_set_ = normalise_selection(scene_, set);
  }
  if (rotate) {
    Bounds b;
    for (ObjectId id : session_->selection()) b.add(scene_.world_bounds(id));
    pivot_ = b.center();
    grab_ = Grab::Rotate;
  } else {
    grab_depth_ =
        std::max(glm::dot(hit->point - session_->camera().eye, camera_axes(session_->camera()).forward), 1e-3f);
    grab_ = Grab::Translate;
  }
}

void Controls::move(glm::vec2 pos) {
  const glm::vec2 d = pos - last_;
  last_ = pos;
  if (grab_ == Grab::None) {
    // Hovering: what a click here would select is a hint for the precompute node.
    const auto hit = trace(pos);
    session_->hover(hit ? pick_set(hit->object) : std::vector<ObjectId>{});
    return;
  }
  if (d.x == 0.0f && d.y == 0.0f) return;
  dragged_ = true;
  const Camera& cam = session_->camera();
  const CameraAxes b = camera_axes(cam);
  switch (grab_) {
    case Grab::Translate: {
      // In the view plane at the grabbed point's depth: it stays under the cursor.
      const float s = pixel_size(grab_depth_);
      translate((d.x * b.right - d.y * b.up) * s);
      break;
    }
    case Grab::Rotate:
      // Dragging right turns the side facing the camera to the right, down turns it down.
      if (d.x != 0.0f) rotate(b.up, d.x * kRotateDegPerPixel, pivot_);
      if (d.y != 0.0f) rotate(b.right, d.y * kRotateDegPerPixel, pivot_);
      break;
    case Grab::Orbit: {
      // The scene turns with the mouse: the eye goes the other way about the target,
      // never over the poles of the camera's up axis.
      const glm::vec3 up = glm::normalize(cam.up);
      glm::vec3 offset = cam.eye - cam.target;
      glm::mat4 yaw = glm::rotate(glm::mat4(1.0f), glm::radians(-d.x * kOrbitDegPerPixel), up);
      offset = glm::vec3(yaw * glm::vec4(offset, 0.0f));
      const float len = glm::length(offset);
      const float polar = std::acos(std::clamp(glm::dot(offset / len, up), -1.0f, 1.0f));
      const float want =
          std::clamp(polar - glm::radians(d.y * kOrbitDegPerPixel), glm::radians(5.0f), glm::radians(175.0f));
      const glm::vec3 right = glm::normalize(glm::cross(up, offset));
      offset = glm::vec3(glm::rotate(glm::mat4(1.0f), polar - want, right) * glm::vec4(offset, 0.0f));
      Camera c = cam;
      c.eye = cam.target + offset;
      set_camera(c);
      break;
    }
    case Grab::None:
      break;
  }
}

void Controls::wheel(const InputEvent& e) {
  if (e.scroll == 0.0f) return;
  const Camera& cam = session_->camera();
  const CameraAxes b = camera_axes(cam);
  float depth = 0.0f;
  if (grab_ == Grab::Translate) {
    depth = grab_depth_;
  } else if (const auto hit = trace(e.pos); hit && selected(hit->object)) {
    depth = glm::dot(hit->point - cam.eye, b.forward);
  }
  if (depth > 0.0f) {
    // Wheel up pushes the selection away, in steps proportional to its distance.
    const float by = e.scroll * kWheelStep * depth;
    translate(b.forward * by);
    if (grab_ == Grab::Translate) grab_depth_ = std::max(grab_depth_ + by, 1e-3f);
    return;
  }
  // Dolly: wheel up moves the eye toward the target, never onto it.
  Camera c = cam;
  const float dist = glm::length(cam.eye - cam.target);
  const float next = std::max(dist * std::pow(1.0f - kWheelStep, e.scroll), 1e-3f);
  c.eye = cam.target - b.forward * next;
  set_camera(c);
}

WindowAction Controls::key(const InputEvent& e) {
  const Camera& cam = session_->camera();
  const CameraAxes b = camera_axes(cam);
  const float step = kFlyStep * glm::length(cam.target - cam.eye);
  glm::vec3 by(0.0f);
  switch (e.key) {
    case 'w':
      by = b.forward * step;
      break;
    case 's':
      by = -b.forward * step;
      break;
    case 'd':
      by = b.right * step;
      break;
    case 'a':
      by = -b.right * step;
      break;
    case 'e':
      by = b.up * step;
      break;
    case 'q':
      by = -b.up * step;
      break;
    case 'p':
      return WindowAction::SaveFrame;
    case 'g':
      return WindowAction::SaveGBuffer;
    case 'h':
      return WindowAction::ShowHelp;
    case kEscape:
      return WindowAction::Quit;
    default:
      return WindowAction::None;
  }
  Camera c = cam;
  c.eye += by;
  c.target += by;
  set_camera(c);
  return WindowAction::None;
}

void Controls::select(std::vector<ObjectId> ids) {
  session_->select(ids);
  ScriptFrame f;
  f.select = session_->selection();
  log_.push_back(std::move(f));
}

void Controls::translate(const glm::vec3& by) {
  const std::vector<ObjectId> sel = session_->selection();
  session_->translate(sel, by);
  ScriptFrame f;
  f.translate = ScriptFrame::Translate{sel, by};
  log_.push_back(std::move(f));
}

void Controls::rotate(const glm::vec3& axis, float deg, const glm::vec3& pivot) {
  const std::vector<ObjectId> sel = session_->selection();
  session_->rotate(sel, axis, deg, pivot);
  ScriptFrame f;
  f.rotate = ScriptFrame::Rotate{sel, axis, deg, pivot};
  log_.push_back(std::move(f));
}

void Controls::set_camera(const Camera& c) {
  session_->set_camera(c);
  ScriptFrame f;
  f.camera = c;
  log_.push_back(std::move(f));
}

std::string Controls::log_json() const { return script_json(log_, scene_.desc()); }

std::vector<std::uint8_t> Controls::selection_mask() const {
  std::vector<std::uint8_t> mask(static_cast<std::size_t>(width_) * height_, 0);
  const auto& sel = session_->selection();
  if (sel.empty()) return mask;
  const CameraRays rays(session_->camera(), width_, height_);
  // Only the pixels inside the selection's projected bounds can see it.
  Bounds b;
  for (ObjectId id : sel) b.add(scene_.world_bounds(id));
  const PixelRect r = screen_rect(rays, b);
  if (r.empty()) return mask;
  std::vector<bool> is_selected(scene_.object_count(), false);
  for (ObjectId id : sel) is_selected[id] = true;
  tbb::parallel_for(r.y0, r.y1, [&](int y) {
    for (int x = r.x0; x < r.x1; ++x) {
      const auto h = intersect(scene_.all().handle(), rays.primary(x, y));
      if (h && is_selected[h->object]) mask[static_cast<std::size_t>(y) * width_ + x] = 1;
    }
  });
  return mask;
}

}  // namespace splitray

