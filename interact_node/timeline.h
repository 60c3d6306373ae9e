// A script played in real time (--realtime): the state at any time between its timed
// frames. The camera goes along the screw path between two timed frames' cameras
// (camera_motion.h), a frame's move (translate, rotate) is spread evenly over the time
// since the frame before, and the rest of it (select, hover) happens at its time. A frame
// without "t_ms" comes one step after the one before.
#pragma once

#include "interact_node/script.h"
#include "interact_node/session.h"

namespace splitray {

class Timeline {
 public:
  // `step_ms`: the time between frames that do not say theirs (a frame at the target rate).
  Timeline(Session& session, double step_ms) : session_(session), step_ms_(step_ms), from_camera_(session.camera()) {}

  // The script's next frame: the timeline goes towards it from where it is.
  void next(const ScriptFrame& frame);
  // When the state of the frame given to next() holds.
  double until_ms() const { return until_ms_; }
  // Brings the session to the state at `t_ms`, between the last frame's time and until_ms().
  void advance(double t_ms);
  // At until_ms(): the frame's state, whole.
  void arrive();

 private:
  Session& session_;
  double step_ms_;
  double from_ms_ = 0.0, until_ms_ = 0.0;
  Camera from_camera_;
  ScriptFrame next_;
  double applied_ = 0.0;  // the share of next_'s moves applied so far
  glm::vec3 pivot_{0.0f}; // next_'s rotation's pivot, fixed for its pieces

  void move_to(double share);
};

}  // namespace splitray
