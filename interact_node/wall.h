// A projection wall: screens fixed in the room (world coordinates), each seen from a
// tracked head through an off-axis frustum, mono or one view per eye. The wall file is
// JSON that a person edits (docs/walls.md):
//   {"size": [1280, 720],
//    "stereo": {"eye_separation": 0.065},            (absent: one view a screen)
//    "head": {"position": [0, 1.7, 0], "right": [1, 0, 0]},   (before the first state)
//    "screens": [{"name": "front", "lower_left": [x,y,z], "lower_right": [x,y,z],
//                 "upper_left": [x,y,z],
//                 "monitor": "DP-1" or 0,            (absent: the primary monitor)
//                 "stereo": "passive"}, ...],        (or "side-by-side", "top-bottom", "quad-buffer")
//    "tracker": {"to_room": [16 numbers, column-major]}}  (absent: mm to m, axes as they are)
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <glm/gtc/matrix_transform.hpp>

#include "core/scene_desc.h"
#include "interact_node/script.h"

namespace splitray {

// How a screen shows its two eyes in stereo: passive, two outputs (one window and one view
// node per eye); side-by-side or top-bottom, one window with both eyes in its halves; or
// quad-buffered, one window of a stereo visual (left and right back buffers).
enum class StereoMode { Passive, SideBySide, TopBottom, QuadBuffer };
// "passive", "side-by-side", "top-bottom", "quad-buffer": as the wall file spells them.
const char* stereo_mode_name(StereoMode mode);

struct WallScreen {
  std::string name;
  Screen screen;
  std::string monitor;  // the monitor its window fills: a name or an index ("" the primary)
  StereoMode stereo = StereoMode::Passive;
};

struct WallConfig {
  std::vector<WallScreen> screens;
  bool stereo = false;
  float eye_separation = 0.065f;  // metres, or the scene's unit
  int width = 1280, height = 720;  // of every view
  HeadPose head;                   // the pose until a tracker says otherwise
  // A tracker's coordinates (DTrack's, in mm) to the room's (the screens'): by default
  // a scale of 1/1000, the tracker's origin and axes being the room's.
  glm::mat4 tracker_to_room = glm::scale(glm::mat4(1.0f), glm::vec3(0.001f));
};

// One image of the wall: a screen seen by one eye (or by the head's centre, mono).
struct WallView {
  std::uint32_t id = 0;  // its index in wall_views(), and its View id on the wire
  std::string name;      // "front", or "front.left" and "front.right" in stereo
  int screen = 0;
  int eye = 0;           // -1 left, +1 right, 0 mono
};

// What one view node renders: a view, or both eyes of a screen whose stereo is not
// passive (its views left then right), laid out in one window.
struct WallOutput {
  std::string name;             // a view's name, or the screen's name for both eyes
  std::vector<WallView> views;  // one, or left and right
  int screen = 0;
  StereoMode layout = StereoMode::Passive;  // Passive: one view fills the window
};

// Throws splitray::Error naming the file and what is wrong.
WallConfig load_wall(const std::string& path);
WallConfig parse_wall(const std::string& text, const std::string& where);

std::vector<WallView> wall_views(const WallConfig& wall);
// A view by name, or a screen's name for both its eyes where its stereo is not passive.
// Throws, listing the names there are, if there is none such.
WallOutput find_output(const WallConfig& wall, const std::string& name);
// The view's off-axis camera for the head at `head`.
Camera view_camera(const WallConfig& wall, const WallView& view, const HeadPose& head);

}  // namespace splitray
