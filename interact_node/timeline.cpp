#include "interact_node/timeline.h"

#include <algorithm>

#include "core/camera_motion.h"

namespace splitray {

void Timeline::next(const ScriptFrame& frame) {
  from_ms_ = until_ms_;
  from_camera_ = session_.camera();
  next_ = frame;
  until_ms_ = frame.t_ms.value_or(from_ms_ + step_ms_);
  applied_ = 0.0;
  if (next_.rotate) {
    // The pieces of a rotation turn about one pivot: the one given, or the centre of the
    // objects' bounds where the rotation starts. Together they are the whole rotation.
    if (next_.rotate->pivot) {
      pivot_ = *next_.rotate->pivot;
    } else {
      Bounds b;
      for (ObjectId id : next_.rotate->objects) b.add(session_.scene().world_bounds(id));
      pivot_ = b.empty() ? glm::vec3(0.0f) : b.center();
    }
  }
}

void Timeline::move_to(double share) {
  const double piece = share - applied_;
  if (!(piece > 0.0)) return;
  if (next_.translate) session_.translate(next_.translate->objects, static_cast<float>(piece) * next_.translate->by);
  if (next_.rotate)
    session_.rotate(next_.rotate->objects, next_.rotate->axis, static_cast<float>(piece) * next_.rotate->deg, pivot_);
  applied_ = share;
}

void Timeline::advance(double t_ms) {
  if (!(until_ms_ > from_ms_)) return;
  const double share = std::clamp((t_ms - from_ms_) / (until_ms_ - from_ms_), 0.0, 1.0);
  if (next_.camera) session_.set_camera(camera_along(from_camera_, *next_.camera, share));
  move_to(share);
}

void Timeline::arrive() {
  if (next_.camera) session_.set_camera(*next_.camera);
  move_to(1.0);
  if (next_.select) session_.select(*next_.select);
  if (next_.hover) session_.hover(*next_.hover);
}

}  // namespace splitray
