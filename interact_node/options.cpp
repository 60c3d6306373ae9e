#include "options.h"

#include <charconv>
#include <cmath>
#include <cstdlib>
#include <cstring>

#include "camera.h"
#include "controls.h"
#include "error.h"
#include "tracer.h"

namespace splitray {

const char* interact_usage() {
  static const std::string usage = std::string(R"(usage: interact_node [options]

Renders a scene with splitray. Without --headless it opens a window of --size pixels
and renders at the window's size (a resize starts a new view state).

options:
  --scene PATH|demo      scene file (.gltf, .glb, .obj) or a built-in scene (default: demo)
)" + std::string(look_usage()) + R"(  --camera VIEW|KEY=VALUE...
                         the start camera: a view framing the whole scene (front, back,
                         left, right, top, iso: 30 deg above, 45 deg to the right), and/or
                         eye=X,Y,Z target=X,Y,Z up=X,Y,Z fov=DEG replacing those of the
                         file's camera or the view (default: the file's camera; without
                         one, iso)
  --exposure EV          scale the image shown by 2^EV (default: 0)
  --headless             render without a window and write the image to --out
  --out FILE|DIR         output image: .exr (linear RGB, float32) or .png (sRGB, 8-bit);
                         with --script, a folder for the frames and stats.json
  --spp N                a still's samples a pixel, stratified, box-filtered (default: 16)
  --max-spp N            window and scripts: once nothing changes, refine the image shown
                         with further sample passes up to N a pixel (default: 16; 1: off)
  --script FILE.json     run a scripted interaction, one output frame per entry
  --frame-format F       exr (default) or png: the scripts' frame_NNNN files
  --mode split|full      split: the paper's path, precompute R, trace only the selected
                         objects O and update R's stored rays (default); full: a full ray
                         trace of every frame (the reference)
  --connect ENDPOINT     take R's G-buffers from a precompute node (tcp://HOST:PORT or
                         ipc://PATH); until one for the current state arrives, frames
                         are traced fully here: it never waits for the precompute node
  --shm NAME             with --connect, on the same host: read frames from the
                         precompute node's shared-memory ring NAME (zero copy)
  --no-hints             with --connect: do not tell the precompute node the selections
                         likely next (the hovered object, the last selections, the
                         objects next to the selection), so that it computes no
                         candidates for them while idle (default: hints on)
  --curve-keys FILE      with --connect: authenticate and encrypt the link with CURVE,
                         with this node's key pair (precompute_node --make-keys makes one)
  --curve-server FILE    with --curve-keys: the precompute node's public key file
  --min-frame-ms N       scripts: give each frame at least N ms (an interactive pace;
                         a precompute node's frames arrive meanwhile)
  --stats-only           scripts: write only stats.json, not the frames (benchmarks)
  --frames-per-precompute K
                         split mode without a precompute node: precompute at most every
                         K frames; camera changes in between show the last exact frame
                         warped to the new camera (default 1: always exact)
  --warp-budget F        the fraction of a warped frame's pixels that holes may re-trace
                         exactly; the rest are filled from neighbours (default 0.03)
  --gbuffer-out FILE.exr write the last frame's G-buffer as a multi-layer EXR (split)
  --debug-out FILE.png   write the last frame's figure-3a view (split): orange = O,
                         blue = R updated (reflection, refraction or shadow of O),
                         grey = R reused unchanged
  --exr-half             write EXR channels as half floats instead of float32
  --size WxH             image size in pixels (default: 1280x720)
  --depth D              ray depth: 0 = primary and shadow rays only, 1 = plus first-order
                         reflection and refraction (default: 3: glass in a mirror); up to
                         16 in every mode (trees are stored sparsely: a depth costs the
                         rays it traces)
  --threads N            worker threads (default: all cores)
  --max-memory MIB       refuse, before any work, a render whose memory is estimated
                         above MIB (default: half of this host's memory)
  --list-objects         print each object's name, id, triangle count and bounds, and the
                         groups (names that select several objects), then exit
  --export-scene FILE    write the loaded scene as glTF (.gltf, buffers embedded) and exit
  --input-script FILE    window: play input events from FILE.json, one a frame, through
                         the same controls as the mouse and keys (see docs/window.md)
  --auto-exit-after-frames N
                         window: close N frames after the input script has played
  --window-dump FILE.png window: at exit, write the last frame as the window showed it
  --state-out FILE.json  window: at exit, write the selections, moves and camera changes
                         made, as a --script that --headless replays to the same state
  --no-overlay           window: no selection highlight and no text overlay

projection walls (see docs/walls.md):
  --wall FILE.json       the wall: its screens' corners, stereo, the starting head pose
  --publish ENDPOINT     with --wall: be the wall's state owner: play --script (its
                         "head" moves the tracked head), and publish every view's state
                         on ENDPOINT (tcp://HOST:PORT or ipc://PATH) until stopped
  --allow-remote         with --publish: allow a tcp address other than loopback
  --wait-subscribers N   with --publish: start the script once N views have subscribed
  --subscribe ENDPOINT   with --wall and --view: render one view of the state owner's
                         states (headless: DIR/frame_vNNNN.exr, the last frame rendered
                         for each state version, and DIR/stats.json at exit)
  --view NAME            the wall's view to render: a screen's name, or NAME.left and
                         NAME.right in stereo
  --until-version N      with --subscribe: exit once state version N has been rendered
                         exactly (from a precompute node's G-buffer, with --connect)
  -h, --help             show this help

)") + window_controls_help();
  return usage.c_str();
}

namespace {

int parse_int(const std::string& flag, const char* text, int lo, int hi) {
  int value = 0;
  const char* end = text + std::strlen(text);
  auto [p, ec] = std::from_chars(text, end, value);
  if (ec != std::errc() || p != end || value < lo || value > hi)
    throw Error(flag + " expects an integer in " + std::to_string(lo) + ".." + std::to_string(hi) + ", got '" + text +
                "'");
  return value;
}

glm::vec3 parse_vec3(const std::string& key, const std::string& text) {
  glm::vec3 v;
  const char* p = text.c_str();
  const char* end = p + text.size();
  for (int c = 0; c < 3; ++c) {
    char* stop = nullptr;
    v[c] = std::strtof(p, &stop);
    const bool last = c == 2;
    if (stop == p || !std::isfinite(v[c]) || (last ? stop != end : (stop == end || *stop != ',')))
      throw Error("--camera " + key + "= expects X,Y,Z, got '" + text + "'");
    p = stop + 1;
  }
  return v;
}

void parse_camera_word(const std::string& word, CameraChoice& c) {
  const auto eq = word.find('=');
  if (eq == std::string::npos) {
    if (c.view) throw Error("--camera takes one view, got a second: '" + word + "'");
    c.view = parse_view_preset(word);
    return;
  }
  const std::string key = word.substr(0, eq), v = word.substr(eq + 1);
  if (key == "eye") {
    c.eye = parse_vec3(key, v);
  } else if (key == "target") {
    c.target = parse_vec3(key, v);
  } else if (key == "up") {
    c.up = parse_vec3(key, v);
  } else if (key == "fov") {
    char* end = nullptr;
    const float f = std::strtof(v.c_str(), &end);
    if (end != v.c_str() + v.size() || !(f > 0.0f && f < 180.0f))
      throw Error("--camera fov= expects degrees in (0, 180), got '" + v + "'");
    c.fov_deg = f;
  } else {
    throw Error("--camera: unknown key '" + key + "' (eye, target, up, fov, or a view: front, back, left, right, top, iso)");
  }
}

}  // namespace

Camera start_camera(const InteractOptions& o, const SceneDesc& scene) {
  const float aspect = static_cast<float>(o.width) / static_cast<float>(o.height);
  Camera c = scene.camera;
  if (o.camera.view || !scene.camera_given)
    c = frame_view(scene.bounds(), o.look.up, o.camera.view.value_or(ViewPreset::Iso), aspect,
                   o.camera.fov_deg.value_or(scene.camera_given ? scene.camera.fov_deg : kFramingFovDeg));
  if (o.camera.eye) c.eye = *o.camera.eye;
  if (o.camera.target) c.target = *o.camera.target;
  if (o.camera.up) c.up = *o.camera.up;
  if (o.camera.fov_deg) c.fov_deg = *o.camera.fov_deg;
  if (o.camera.given()) c.screen.reset();
  if (const std::string problem = camera_problem(c); !problem.empty()) throw Error("--camera: the camera " + problem);
  return c;
}

InteractOptions parse_interact_options(int argc, const char* const* argv) {
  InteractOptions o;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    auto value = [&]() -> const char* {
      if (i + 1 >= argc) throw Error(arg + " needs a value");
      return argv[++i];
    };
    if (arg == "-h" || arg == "--help") {
      o.help = true;
    } else if (arg == "--scene") {
      o.scene = value();
    } else if (arg == "--headless") {
      o.headless = true;
    } else if (arg == "--out") {
      o.out = value();
    } else if (arg == "--exr-half") {
      o.exr_pixel = ExrPixel::Half;
    } else if (arg == "--size") {
      const std::string s = value();
      const auto x = s.find('x');
      if (x == std::string::npos) throw Error("--size expects WxH, e.g. 1280x720, got '" + s + "'");
      o.width = parse_int("--size", s.substr(0, x).c_str(), 1, 16384);
      o.height = parse_int("--size", s.substr(x + 1).c_str(), 1, 16384);
    } else if (arg == "--depth") {
      o.depth = parse_int(arg, value(), 0, kMaxDepth);
    } else if (arg == "--lights") {
      o.look.lights = parse_lights_mode(value());
    } else if (arg == "--up") {
      o.look.up = parse_up_axis(value());
    } else if (arg == "--camera") {
      if (i + 1 >= argc || std::strncmp(argv[i + 1], "--", 2) == 0)
        throw Error("--camera needs a view (front, back, left, right, top, iso) or KEY=VALUE words");
      // Every following word up to the next option.
      while (i + 1 < argc && std::strncmp(argv[i + 1], "--", 2) != 0) parse_camera_word(argv[++i], o.camera);
    } else if (arg == "--spp") {
      o.spp = parse_int(arg, value(), 1, kMaxSpp);
    } else if (arg == "--no-hints") {
      o.hints = false;
    } else if (arg == "--max-spp") {
      o.max_spp = parse_int(arg, value(), 1, kMaxSpp);
    } else if (arg == "--exposure") {
      const std::string v = value();
      char* end = nullptr;
      o.exposure = std::strtof(v.c_str(), &end);
      if (end != v.c_str() + v.size() || !(o.exposure >= -20.0f && o.exposure <= 20.0f))
        throw Error("--exposure expects EV in [-20, 20], got '" + v + "'");
    } else if (arg == "--frame-format") {
      const std::string f = value();
      if (f != "exr" && f != "png") throw Error("--frame-format expects exr or png, got '" + f + "'");
      o.frame_png = f == "png";
    } else if (arg == "--threads") {
      o.threads = parse_int(arg, value(), 1, 1024);
    } else if (arg == "--max-memory") {
      o.max_memory_mib = static_cast<std::size_t>(parse_int(arg, value(), 1, 1 << 30));
    } else if (arg == "--script") {
      o.script = value();
    } else if (arg == "--mode") {
      const std::string m = value();
      if (m != "split" && m != "full") throw Error("--mode expects split or full, got '" + m + "'");
      o.full_mode = m == "full";
    } else if (arg == "--connect") {
      o.connect = value();
    } else if (arg == "--curve-keys") {
      o.curve_keys = value();
    } else if (arg == "--curve-server") {
      o.curve_server = value();
    } else if (arg == "--shm") {
      o.shm = value();
    } else if (arg == "--frames-per-precompute") {
      o.frames_per_precompute = parse_int(arg, value(), 1, 100000);
    } else if (arg == "--warp-budget") {
      const std::string v = value();
      char* end = nullptr;
      o.warp_budget = std::strtod(v.c_str(), &end);
      if (end != v.c_str() + v.size() || !(o.warp_budget >= 0.0 && o.warp_budget <= 1.0))
        throw Error("--warp-budget expects a fraction in [0, 1], got '" + v + "'");
    } else if (arg == "--stats-only") {
      o.stats_only = true;
    } else if (arg == "--min-frame-ms") {
      o.min_frame_ms = parse_int(arg, value(), 0, 60000);
    } else if (arg == "--gbuffer-out") {
      o.gbuffer_out = value();
    } else if (arg == "--debug-out") {
      o.debug_out = value();
    } else if (arg == "--list-objects") {
      o.list_objects = true;
    } else if (arg == "--export-scene") {
      o.export_scene = value();
    } else if (arg == "--input-script") {
      o.input_script = value();
    } else if (arg == "--auto-exit-after-frames") {
      o.auto_exit_after_frames = parse_int(arg, value(), 1, 1000000);
    } else if (arg == "--window-dump") {
      o.window_dump = value();
    } else if (arg == "--state-out") {
      o.state_out = value();
    } else if (arg == "--no-overlay") {
      o.overlay = false;
    } else if (arg == "--wall") {
      o.wall = value();
    } else if (arg == "--publish") {
      o.publish = value();
    } else if (arg == "--subscribe") {
      o.subscribe = value();
    } else if (arg == "--view") {
      o.view = value();
    } else if (arg == "--allow-remote") {
      o.allow_remote = true;
    } else if (arg == "--wait-subscribers") {
      o.wait_subscribers = parse_int(arg, value(), 0, 1024);
    } else if (arg == "--until-version") {
      o.until_version = parse_int(arg, value(), 1, 1000000000);
    } else {
      throw Error("unknown option '" + arg + "' (see --help)");
    }
  }
  return o;
}

}  // namespace splitray
