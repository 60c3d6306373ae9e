// interact_node's command line.
#pragma once

#include <cstddef>
#include <iosfwd>
#include <optional>
#include <string>
#include <vector>

#include "core/image.h"
#include "core/scene_look.h"

namespace splitray {

// The default ray depth: glass seen directly and in a mirror looks like glass (mirror,
// front face, back face, what is behind).
inline constexpr int kDefaultDepth = 3;
// Samples a pixel: a still's, and the most that refinement at rest accumulates.
inline constexpr int kDefaultStillSpp = 16;
inline constexpr int kDefaultMaxSpp = 16;
inline constexpr int kMaxSpp = 4096;
// A wall's swap barrier: how long the views of a version may take to be ready for it
// before the owner swaps without the late ones.
inline constexpr int kDefaultSwapTimeoutMs = 200;
// A wall's view: the newest versions whose frames stay in --out and --window-dump (a
// tracked head makes 60 versions a second: 5.7 MB/s of EXR at 640x360).
inline constexpr int kDefaultKeptFrames = 256;

// --camera: a preset framing of the scene's bounds, and fields that replace the start
// camera's (the file's, or the preset's).
struct CameraChoice {
  std::optional<ViewPreset> view;
  std::optional<glm::vec3> eye, target, up;
  std::optional<float> fov_deg;
  bool given() const { return view || eye || target || up || fov_deg; }
};

struct InteractOptions {
  std::string scene = "demo";
  bool headless = false;
  bool list_objects = false;
  bool help = false;
  int width = 1280, height = 720;
  bool size_given = false;       // --size was given (a wall view: windowed at it, not full screen)
  int depth = kDefaultDepth;
  Look look;                     // --lights, --up: what the file leaves out (scene_look.h)
  CameraChoice camera;           // --camera: a preset view, or eye, target, up, fov
  int spp = kDefaultStillSpp;    // a still's samples a pixel
  int max_spp = kDefaultMaxSpp;  // window and scripts: refinement at rest up to this
  float exposure = 0.0f;         // EV: the image shown is scaled by 2^exposure
  bool frame_png = false;        // --frame-format png: scripts write frame_NNNN.png
  int threads = 0;  // 0: all cores
  std::size_t max_memory_mib = 0;  // refuse a render estimated above this (0: half the host's memory)
  std::string out;
  std::string export_scene;
  std::string script;      // headless script: --out is then a folder
  bool full_mode = false;  // --mode full: ray-trace every frame fully
  std::string gbuffer_out; // multi-layer EXR of the last frame's G-buffer
  std::string debug_out;   // the paper's figure 3a view of the last frame
  std::string connect;     // a precompute node's endpoint: R comes from there
  std::string shm;         // same host: read its frames from this shared-memory ring
  bool hints = true;       // with --connect: hint the selections likely next (speculative precomputes)
  std::string curve_keys;   // this node's CURVE key pair, for an authenticated link
  std::string curve_server; // the precompute node's public key file
  std::string curve_bus;    // a wall's view: the state owner's public key file (CURVE on the state bus)
  int min_frame_ms = 0;    // scripts: each frame takes at least this long (an interactive pace)
  bool realtime = false;   // scripts: played in real time, each frame shown the state at its start (timeline.h)
  std::optional<double> target_hz;  // the frame budget's rate; unset: kDefaultTargetHz in the window and in real time
  bool predict = true;     // with --connect, while the camera moves: ask for where it will be
  bool measure_error = false;  // scripts: each frame that is not exact measured against the full trace of its state
  bool stats_only = false; // scripts: write stats.json, not the frames
  int frames_per_precompute = 1;  // split, embedded: camera changes warp between precomputes
  double warp_budget = 0.03;      // fraction of a warped frame's pixels that may be re-traced
  ExrPixel exr_pixel = ExrPixel::Float;
  // The window (no --headless).
  std::string input_script;     // input events applied one a frame, as if typed and clicked
  int auto_exit_after_frames = 0;  // > 0: close this many frames after the input script
  std::string window_dump;      // at exit: the window's last frame as shown, a PNG
  std::string state_out;        // at exit: the Session calls made, as a --script to replay
  bool overlay = true;          // the selection's highlight and the text overlay
  // Projection walls (wall.h).
  std::string wall;             // the wall file: screens, stereo, starting head pose
  std::string publish;          // the state owner: runs --script, publishes every view's state
  std::string subscribe;        // a wall's view: takes the state owner's states from here
  std::string view;             // the view this node renders ("front.left", ...)
  bool allow_remote = false;    // --publish on an address other than loopback
  int wait_subscribers = 0;     // the state owner: wait for this many views before the script
  long until_version = 0;       // a view: exit once this state version has been rendered exactly
  std::string tracker;          // the state owner: DTrack2 datagrams on udp://[HOST]:PORT move the head
  std::vector<std::string> curve_allow;  // the state owner: the only views' public keys let in (none: any)
  int tracker_body = 0;         // the tracked body that is the head
  std::string barrier;          // the swap barrier's endpoint: the owner binds it, views connect
  int swap_timeout_ms = kDefaultSwapTimeoutMs;
  int keep_frames = kDefaultKeptFrames;  // a view: the newest versions' frames kept (0: all)
  std::string monitor;          // a wall view's window: full screen on this monitor (name or index)
};

// The frame budget's rate that `o` asks for: --target-hz, else kDefaultTargetHz in the
// window and with --realtime, else 0 (no budget: every frame as exact as it can be).
double target_hz(const InteractOptions& o);

// Throws splitray::Error with a one-line message on a bad command line. With -h or --help,
// writes the help (each option with its default, then `help_footer`) to `help_out` and
// sets `help`.
InteractOptions parse_interact_options(int argc, const char* const* argv, std::ostream& help_out,
                                       const std::string& help_footer = "");
// The combinations of options that do not go together, each refused in one line (the
// parser calls it; tests and other front ends may too).
void validate(const InteractOptions& o);
// The camera a session starts with: --camera applied to the scene's, and a scene without
// a camera of its own framed at the image's aspect.
Camera start_camera(const InteractOptions& o, const SceneDesc& scene);

}  // namespace splitray
