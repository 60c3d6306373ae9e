// Headless scripts: a JSON list of frames, each with the events to apply before it is
// rendered. Format (every key optional; {} renders the next frame unchanged):
//   {"frames": [ {"camera": {"eye": [x,y,z], "target": [x,y,z], "up": [x,y,z], "fov_deg": 45},
//                 "select": ["door", ...], "hover": ["door", ...],
//                 "translate": {"object": "door", "by": [dx,dy,dz]},
//                 "rotate": {"object": "door", "axis": [x,y,z], "deg": 10, "pivot": [x,y,z]},
//                 "head": {"position": [x,y,z], "right": [x,y,z]}, "t_ms": 0}, ... ]}
// "head" is a projection wall's tracked head (see wall.h); "camera" and "head" persist
// from frame to frame, each key of theirs separately. "hover" names what a click under
// the pointer would select (as "select" names it; [] is the pointer on nothing), and
// persists too: a hint for the precompute node (docs/two_process.md). "t_ms" is when the
// frame's state holds, in ms from the script's start (not decreasing from frame to
// frame): with --realtime the frames shown are rendered each for the state at its own
// start time, the camera between two timed frames on the path between their cameras and
// a move spread over the time since the frame before (timeline.h).
#pragma once

#include <cstddef>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <glm/glm.hpp>

#include "core/scene_desc.h"

namespace splitray {

// A tracked head: where it is, and the direction from its left eye to its right eye.
struct HeadPose {
  glm::vec3 position{0.0f, 1.7f, 0.0f};
  glm::vec3 right{1.0f, 0.0f, 0.0f};  // unit

  bool operator==(const HeadPose&) const = default;
};

struct ScriptFrame {
  std::optional<double> t_ms;
  std::optional<Camera> camera;
  std::optional<HeadPose> head;
  std::optional<std::vector<ObjectId>> select;  // resolved names; empty releases all
  std::optional<std::vector<ObjectId>> hover;   // what a click would select; empty: nothing
  struct Translate {
    std::vector<ObjectId> objects;
    glm::vec3 by;
  };
  struct Rotate {
    std::vector<ObjectId> objects;
    glm::vec3 axis;
    float deg;
    std::optional<glm::vec3> pivot;  // default: the centre of the objects' bounds
  };
  std::optional<Translate> translate;
  std::optional<Rotate> rotate;
};

// Parses and resolves names against `scene`. Errors name the file and the frame's index.
// Calls `on_frame` with each frame in order as soon as the parser has it, keeping none of
// them: memory stays flat in the number of frames (a run of millions of frames parses it
// twice, once to check it all before any work and once as it renders). `on_frame` returns
// false to stop there. Returns the number of frames given to it.
std::size_t for_each_script_frame(const std::string& text, const std::string& where, const SceneDesc& scene,
                                  const Camera& start,
                                  const std::function<bool(std::size_t index, const ScriptFrame&)>& on_frame);
// The text of a script file; Error naming it if it cannot be read.
std::string read_script(const std::string& path);
std::vector<ScriptFrame> load_script(const std::string& path, const SceneDesc& scene, const Camera& start);
std::vector<ScriptFrame> parse_script(const std::string& text, const std::string& where, const SceneDesc& scene,
                                      const Camera& start);

// The text of a script that replays `log` (what --state-out writes), objects by name:
// each object once, a group's name where the objects are all of that group. Floats keep
// their round-trip precision, so a replay is bit-exact. Error if an object cannot be
// named alone (its name is a group's).
std::string script_json(const std::vector<ScriptFrame>& log, const SceneDesc& scene);

}  // namespace splitray
