// The window's input logic without a window: mouse and key events become Session calls
// (select, translate, rotate, set_camera), so tests and input scripts drive exactly what
// a user's hands do. Positions are in render pixels: x right, y down, continuous, (0, 0)
// the top-left corner of the image, pixel (i, j) covering [i, i+1) x [j, j+1).
#pragma once

#include <glm/glm.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/scene.h"
#include "interact_node/script.h"
#include "interact_node/session.h"

namespace splitray {

enum class MouseButton { Left, Right, Middle };

struct Modifiers {
  bool shift = false, ctrl = false, alt = false;
};

struct InputEvent {
  enum class Kind { Press, Release, Move, Scroll, Key };
  Kind kind = Kind::Move;
  MouseButton button = MouseButton::Left;  // Press, Release
  glm::vec2 pos{0.0f};                     // Press, Release, Move, Scroll
  Modifiers mods;                          // Press, Scroll, Key
  float scroll = 0.0f;                     // Scroll: notches, positive away from the user
  char key = 0;                            // Key: lower-case letter, or kEscape
};
inline constexpr char kEscape = 27;

// What the window has to do after an event (controls change only the Session).
enum class WindowAction { None, SaveFrame, SaveGBuffer, ShowHelp, Quit };

// The controls, one line each, for --help and the `h` key.
const char* window_controls_help();

class Controls {
 public:
  // `session` renders `width` x `height` pixels; it must outlive its use here.
  Controls(const Scene& scene, Session& session, int width, int height);
  // After a resize: the new Session (camera and selection already carried over).
  void set_session(Session& session, int width, int height);

  WindowAction handle(const InputEvent& e);

  // The object under a render pixel position, by the primary ray through that pixel.
  std::optional<ObjectId> pick(glm::vec2 pos) const;
  // What a click on `id` selects: the smallest group containing it, or `id` alone.
  std::vector<ObjectId> pick_set(ObjectId id) const;
  // Whether a drag is in progress (the selection or the camera follows the mouse).
  bool grabbing() const { return grab_ != Grab::None; }

  // Every Session call made so far, as script frames with names: replaying them with
  // --headless --script reaches the same state, transform for transform.
  const std::vector<ScriptFrame>& log() const { return log_; }
  // The log as a script's text (script_json), what --state-out writes.
  std::string log_json() const;

  // The selected objects' ids seen by the primary rays, one byte a pixel (1 where a
  // selected object is the first hit), for the highlight; traced only inside the
  // selection's projected bounds.
  std::vector<std::uint8_t> selection_mask() const;

  // Tuning: degrees per pixel for rotation and orbit, the fly step and the wheel step,
  // as fractions of the distance to the target (fly) or to the grabbed point (wheel).
  static constexpr float kRotateDegPerPixel = 0.5f;
  static constexpr float kOrbitDegPerPixel = 0.3f;
  static constexpr float kFlyStep = 0.05f;
  static constexpr float kWheelStep = 0.1f;

 private:
  enum class Grab { None, Translate, Rotate, Orbit };

  struct Hit {
    ObjectId object;
    glm::vec3 point;
  };
  std::optional<Hit> trace(glm::vec2 pos) const;
  bool selected(ObjectId id) const;
  // World length of one pixel at view depth `depth`.
  float pixel_size(float depth) const;

  void press(const InputEvent& e);
  void move(glm::vec2 pos);
  void wheel(const InputEvent& e);
  WindowAction key(const InputEvent& e);

  void select(std::vector<ObjectId> ids);
  void translate(const glm::vec3& by);
  void rotate(const glm::vec3& axis, float deg, const glm::vec3& pivot);
  void set_camera(const Camera& c);

  const Scene& scene_;
  Session* session_;
  int width_, height_;
  Grab grab_ = Grab::None;
  glm::vec2 last_{0.0f};
  float grab_depth_ = 1.0f;                         // Translate: view depth of the grabbed point
  glm::vec3 pivot_{0.0f};                           // Rotate: the selection's bounds centre at the grab
  bool dragged_ = false;                            // the mouse moved since the press
  std::optional<std::vector<ObjectId>> click_set_;  // pressed on a selected object: its set
  std::vector<ScriptFrame> log_;
};

}  // namespace splitray
