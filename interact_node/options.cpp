#include "interact_node/options.h"

#include <charconv>
#include <cmath>
#include <cstdlib>
#include <cstring>

#include "core/camera.h"
#include "cli/cli.h"
#include "core/error.h"
#include "core/tracer.h"
#include "interact_node/frame_budget.h"

namespace splitray {

namespace {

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
    c = frame_view(scene.model_bounds(), o.look.up, o.camera.view.value_or(ViewPreset::Iso), aspect,
                   o.camera.fov_deg.value_or(scene.camera_given ? scene.camera.fov_deg : kFramingFovDeg));
  if (o.camera.eye) c.eye = *o.camera.eye;
  if (o.camera.target) c.target = *o.camera.target;
  if (o.camera.up) c.up = *o.camera.up;
  if (o.camera.fov_deg) c.fov_deg = *o.camera.fov_deg;
  if (o.camera.given()) c.screen.reset();
  if (const std::string problem = camera_problem(c); !problem.empty()) throw Error("--camera: the camera " + problem);
  return c;
}

namespace {

// Declares every option of interact_node on `app`, writing into `o`.
void declare(CLI::App& app, InteractOptions& o) {
  cli::configure(app);
  app.add_option("--scene", o.scene, "scene file (.gltf, .glb, .obj) or a built-in scene")->type_name("PATH|demo");
  cli::add_look(app, o.look);
  app.add_option_function<std::vector<std::string>>(
         "--camera",
         [&o](const std::vector<std::string>& words) {
           for (const std::string& w : words) parse_camera_word(w, o.camera);
         },
         "the start camera: a view framing the whole scene (front, back, left, right, top, iso: 30 deg above, "
         "45 deg to the right), and/or eye=X,Y,Z target=X,Y,Z up=X,Y,Z fov=DEG replacing those of the file's "
         "camera or the view (default: the file's camera; without one, iso)")
      ->type_name("VIEW|KEY=VALUE...")
      ->expected(1, 8)
      ->default_str("");
  app.add_option("--exposure", o.exposure, "scale the image shown by 2^EV")->type_name("EV")->check(CLI::Range(-20.0f, 20.0f));
  app.add_flag("--headless", o.headless, "render without a window and write the image to --out");
  app.add_option("--out", o.out,
                 "output image: .exr (linear RGB, float32) or .png (sRGB, 8-bit); with --script, a folder for the "
                 "frames and stats.json")
      ->type_name("FILE|DIR");
  app.add_option("--spp", o.spp, "a still's samples a pixel, stratified, box-filtered")->type_name("N")->check(CLI::Range(1, kMaxSpp));
  app.add_option("--max-spp", o.max_spp,
                 "window and scripts: once nothing changes, refine the image shown with further sample passes up to N "
                 "a pixel (1: off)")
      ->type_name("N")
      ->check(CLI::Range(1, kMaxSpp));
  app.add_option("--script", o.script, "run a scripted interaction, one output frame per entry")->type_name("FILE.json");
  app.add_option_function<std::string>(
         "--frame-format", [&o](const std::string& f) { o.frame_png = f == "png"; }, "the scripts' frame_NNNN files")
      ->type_name("exr|png")
      ->check(CLI::IsMember({"exr", "png"}))
      ->default_str("exr");
  app.add_option_function<std::string>(
         "--mode", [&o](const std::string& m) { o.full_mode = m == "full"; },
         "split: the paper's path, precompute R, trace only the selected objects O and update R's stored rays; "
         "full: a full ray trace of every frame (the reference)")
      ->type_name("split|full")
      ->check(CLI::IsMember({"split", "full"}))
      ->default_str("split");
  app.add_option("--connect", o.connect,
                 "take R's G-buffers from a precompute node (tcp://HOST:PORT or ipc://PATH); until one for the "
                 "current state arrives, frames are traced fully here: it never waits for the precompute node; "
                 "several, EP1,EP2,...: one precompute node a band of the view's rows, top first (row bands)")
      ->type_name("ENDPOINT[,ENDPOINT...]");
  app.add_option("--shm", o.shm,
                 "with --connect, on the same host: read frames from the precompute node's shared-memory ring NAME "
                 "(zero copy)")
      ->type_name("NAME");
  app.add_flag_callback("--no-hints", [&o] { o.hints = false; },
                        "with --connect: do not tell the precompute node the selections likely next (the hovered "
                        "object, the last selections, the objects next to the selection), so that it computes no "
                        "candidates for them while idle (hints are on by default)");
  app.add_option("--curve-keys", o.curve_keys,
                 "with --connect: authenticate and encrypt the link with CURVE, with this node's key pair "
                 "(precompute_node --make-keys makes one)")
      ->type_name("FILE");
  app.add_option("--curve-server", o.curve_server, "with --curve-keys: the precompute node's public key file")->type_name("FILE");
  cli::add_curve_allow(app, o.curve_allow, "the wall's views (a state owner, with --publish: on its bus and barrier)");
  app.add_option("--curve-bus", o.curve_bus,
                 "a wall's view, with --curve-keys: the state owner's public key file (the owner's --curve-keys "
                 "then authenticate and encrypt its state bus)")
      ->type_name("FILE");
  app.add_option("--min-frame-ms", o.min_frame_ms,
                 "scripts: give each frame at least N ms (an interactive pace; a precompute node's frames arrive "
                 "meanwhile)")
      ->type_name("N")
      ->check(CLI::Range(0, 60000));
  app.add_flag("--stats-only", o.stats_only, "scripts: write only stats.json, not the frames (benchmarks)");
  app.add_flag("--realtime", o.realtime,
               "scripts: play in real time: a frame's \"t_ms\" is when its state holds (ms from the start; without "
               "it, a frame at the target rate after the one before); each frame shown is rendered for the state at "
               "its own start, the camera and the moves in between interpolated; the frames shown are written after "
               "the run (docs/warping.md)");
  app.add_option_function<double>(
         "--target-hz", [&o](double hz) { o.target_hz = hz; },
         "the frame budget, 1000/HZ ms: frames that cannot be exact (the camera moves) choose what fits: a warp "
         "with as many traced rays as fit, or a reduced-resolution trace refined over the frames after; 0: none "
         "(default: " + std::to_string(static_cast<int>(kDefaultTargetHz)) + " in the window and with --realtime, "
         "none otherwise)")
      ->type_name("HZ")
      ->check(CLI::Range(0.0, 1000.0));
  app.add_flag_callback("--no-predict", [&o] { o.predict = false; },
                        "with --connect and a frame budget: while the camera moves, ask the precompute node for the "
                        "camera as it is, not for where it will be when the G-buffer arrives (prediction is on by "
                        "default)");
  app.add_flag("--measure-error", o.measure_error,
               "scripts: measure each frame that is not exact against the full trace of its state (PSNR, "
               "psnr_db in stats.json), after the frame, or after the run with --realtime");
  app.add_option("--frames-per-precompute", o.frames_per_precompute,
                 "split mode without a precompute node: precompute at most every K frames; camera changes in between "
                 "show the last exact frame warped to the new camera (1: always exact)")
      ->type_name("K")
      ->check(CLI::Range(1, 100000));
  app.add_option("--warp-budget", o.warp_budget,
                 "the fraction of a warped frame's pixels that holes may re-trace exactly; the rest are filled from "
                 "neighbours")
      ->type_name("F")
      ->check(CLI::Range(0.0, 1.0));
  app.add_option("--gbuffer-out", o.gbuffer_out, "write the last frame's G-buffer as a multi-layer EXR (split)")
      ->type_name("FILE.exr");
  app.add_option("--debug-out", o.debug_out,
                 "write the last frame's figure-3a view (split): orange = O, blue = R updated (reflection, refraction "
                 "or shadow of O), grey = R reused unchanged")
      ->type_name("FILE.png");
  app.add_flag_callback("--exr-half", [&o] { o.exr_pixel = ExrPixel::Half; },
                        "write EXR channels as half floats instead of float32");
  cli::add_size(app, o.width, o.height)->each([&o](const std::string&) { o.size_given = true; });
  cli::add_depth(app, o.depth);
  cli::add_threads(app, o.threads);
  app.add_option("--max-memory", o.max_memory_mib,
                 "refuse, before any work, a render whose memory is estimated above MIB (0: half of this host's "
                 "memory)")
      ->type_name("MIB")
      ->check(CLI::Range(std::size_t{0}, std::size_t{1} << 30));
  app.add_flag("--list-objects", o.list_objects,
               "print each object's name, id, triangle count and bounds, and the groups (names that select several "
               "objects), then exit");
  app.add_option("--export-scene", o.export_scene, "write the loaded scene as glTF (.gltf, buffers embedded) and exit")
      ->type_name("FILE");

  const char* window = "Window";
  app.add_option("--input-script", o.input_script,
                 "play input events from FILE.json, one a frame, through the same controls as the mouse and keys "
                 "(docs/window.md)")
      ->type_name("FILE")
      ->group(window);
  app.add_option("--auto-exit-after-frames", o.auto_exit_after_frames, "close N frames after the input script has played")
      ->type_name("N")
      ->check(CLI::Range(1, 1000000))
      ->group(window);
  app.add_option("--window-dump", o.window_dump, "at exit, write the last frame as the window showed it (a wall's view: a folder, with "
                 "shown_vNNNN.png for each state version, the last frame shown of it)")
      ->type_name("FILE.png")
      ->group(window);
  app.add_option("--state-out", o.state_out,
                 "at exit, write the selections, moves and camera changes made, as a --script that --headless "
                 "replays to the same state")
      ->type_name("FILE.json")
      ->group(window);
  app.add_flag_callback("--no-overlay", [&o] { o.overlay = false; }, "no selection highlight and no text overlay")
      ->group(window);

  const char* walls = "Projection walls (docs/walls.md)";
  app.add_option("--wall", o.wall, "the wall: its screens' corners, stereo, the starting head pose")
      ->type_name("FILE.json")
      ->group(walls);
  app.add_option("--publish", o.publish,
                 "with --wall: be the wall's state owner: play --script (its \"head\" moves the tracked head), and "
                 "publish every view's state on ENDPOINT (tcp://HOST:PORT or ipc://PATH) until stopped")
      ->type_name("ENDPOINT")
      ->group(walls);
  app.add_flag("--allow-remote", o.allow_remote,
               "with --publish: allow a tcp address other than loopback, and a --tracker on any interface")->group(walls);
  app.add_option("--wait-subscribers", o.wait_subscribers, "with --publish: start the script once N views have subscribed")
      ->type_name("N")
      ->check(CLI::Range(0, 1024))
      ->group(walls);
  app.add_option("--subscribe", o.subscribe,
                 "with --wall and --view: render one view of the state owner's states (headless: DIR/frame_vNNNN.exr, "
                 "the last frame rendered for each state version, and DIR/stats.json at exit)")
      ->type_name("ENDPOINT")
      ->group(walls);
  app.add_option("--view", o.view, "the wall's view to render: a screen's name, or NAME.left and NAME.right in stereo")
      ->type_name("NAME")
      ->group(walls);
  app.add_option("--tracker", o.tracker,
                 "with --publish: move the head as an ART DTrack2 stream says, read on udp://:PORT (or "
                 "udp://HOST:PORT); the wall file's 'tracker' maps its coordinates to the room's")
      ->type_name("ENDPOINT")
      ->group(walls);
  app.add_option("--tracker-body", o.tracker_body, "with --tracker: the id of the body that is the head")
      ->type_name("N")
      ->check(CLI::Range(0, 1000))
      ->group(walls);
  app.add_option("--barrier", o.barrier,
                 "a swap barrier next to the state bus (tcp://HOST:PORT or ipc://PATH): the owner binds it, and each "
                 "view says there when its frame of a state is ready, then shows it when the owner says swap")
      ->type_name("ENDPOINT")
      ->group(walls);
  app.add_option("--swap-timeout-ms", o.swap_timeout_ms,
                 "with --publish and --barrier: swap a version without the views not ready for it within N ms")
      ->type_name("N")
      ->check(CLI::Range(1, 60000))
      ->group(walls);
  app.add_option("--monitor", o.monitor,
                 "a wall's view in a window: full screen on this monitor (its name, or an index from 0), instead of "
                 "the wall file's; --size instead opens a window of that size")
      ->type_name("NAME|N")
      ->group(walls);
  app.add_option("--keep-frames", o.keep_frames,
                 "with --subscribe: keep the frames of the newest N state versions in --out and --window-dump, "
                 "removing older ones as new ones are written (0: keep all)")
      ->type_name("N")
      ->check(CLI::Range(0, 1000000000))
      ->default_val(kDefaultKeptFrames)
      ->group(walls);
  app.add_option("--until-version", o.until_version,
                 "with --subscribe: exit once state version N has been rendered exactly (from a precompute node's "
                 "G-buffer, with --connect)")
      ->type_name("N")
      ->check(CLI::Range(1L, 1000000000L))
      ->default_str("")
      ->group(walls);
}

}  // namespace

double target_hz(const InteractOptions& o) {
  if (o.target_hz) return *o.target_hz;
  const bool window = !o.headless && o.publish.empty() && o.subscribe.empty();
  return window || o.realtime ? kDefaultTargetHz : 0.0;
}

void validate(const InteractOptions& o) {
  const bool wall_role = !o.publish.empty() || !o.subscribe.empty() || !o.view.empty();
  if (wall_role) {
    if (o.wall.empty()) throw Error("--publish, --subscribe and --view need --wall (the wall file)");
    if (!o.publish.empty() && !o.subscribe.empty()) throw Error("--publish and --subscribe are two nodes' roles");
    if (!o.subscribe.empty() && o.view.empty()) throw Error("--subscribe needs --view (the view to render)");
    if (!o.view.empty() && o.subscribe.empty()) throw Error("--view needs --subscribe (the state owner's endpoint)");
    if (!o.monitor.empty() && (o.subscribe.empty() || o.headless))
      throw Error("--monitor is for a wall's view in a window (--subscribe without --headless)");
    if (!o.monitor.empty() && o.size_given) throw Error("--monitor (full screen) and --size (a window) exclude each other");
    if (!o.subscribe.empty() && !o.headless)
      for (const auto& [given, name] : {std::pair{!o.input_script.empty(), "--input-script"},
                                        std::pair{o.auto_exit_after_frames > 0, "--auto-exit-after-frames"},
                                        std::pair{!o.state_out.empty(), "--state-out"}})
        if (given) throw Error(std::string(name) + " is for the interactive window, not a wall's view");
    if (!o.subscribe.empty() && o.max_spp != kDefaultMaxSpp)
      throw Error("--max-spp is for a single view: a wall's views show one exact frame a version, not refined at rest");
    if (!o.subscribe.empty() && !o.shm.empty())
      throw Error("--shm serves one interact node a host; a wall's views take frames over --connect");
  } else if (!o.wall.empty()) {
    throw Error("--wall needs --publish (the state owner) or --subscribe and --view (a view)");
  }
  if (!o.barrier.empty() && o.publish.empty() && o.subscribe.empty())
    throw Error("--barrier needs --publish (the owner binds it) or --subscribe (a view connects to it)");
  if (o.swap_timeout_ms != kDefaultSwapTimeoutMs && (o.barrier.empty() || o.publish.empty()))
    throw Error("--swap-timeout-ms needs --publish and --barrier");
  if (!o.monitor.empty() && !wall_role) throw Error("--monitor is for a wall's view in a window");
  if (o.publish.empty() && (o.allow_remote || o.wait_subscribers > 0 || !o.tracker.empty()))
    throw Error("--allow-remote, --wait-subscribers and --tracker need --publish (the wall's state owner)");
  if (o.tracker.empty() && o.tracker_body != 0) throw Error("--tracker-body needs --tracker");
  if (o.subscribe.empty() && o.until_version > 0) throw Error("--until-version needs --subscribe (a wall's view)");
  if (o.subscribe.empty() && o.keep_frames != kDefaultKeptFrames)
    throw Error("--keep-frames needs --subscribe (a wall's view)");

  const bool window = !o.headless && !o.list_objects && o.export_scene.empty() && !wall_role;
  if (window && !o.script.empty()) throw Error("--script needs --headless (the window takes --input-script)");
  if (!window) {
    for (const auto& [given, name] : {std::pair{!o.input_script.empty(), "--input-script"},
                                      std::pair{o.auto_exit_after_frames > 0, "--auto-exit-after-frames"},
                                      std::pair{!o.window_dump.empty(), "--window-dump"},
                                      std::pair{!o.state_out.empty(), "--state-out"},
                                      std::pair{!o.overlay, "--no-overlay"}})
      if (given && o.headless) throw Error(std::string(name) + " is for the window: it does nothing with --headless");
  }
  if ((o.realtime || o.measure_error) && o.script.empty())
    throw Error("--realtime and --measure-error are for a --script");
  if (o.realtime && o.min_frame_ms > 0) throw Error("--realtime paces the frames at --target-hz; --min-frame-ms is for scripts not in real time");
  if (wall_role && o.target_hz) throw Error("--target-hz is for one view (the window or a script), not a wall's");
  if (o.headless && o.out.empty() && !o.list_objects && o.export_scene.empty())
    throw Error("--headless needs --out (a .exr or .png file; a folder with --script)");
  if (o.full_mode && (!o.gbuffer_out.empty() || !o.debug_out.empty()))
    throw Error("--gbuffer-out and --debug-out need --mode split");

  if (!o.shm.empty() && o.connect.empty()) throw Error("--shm needs --connect (the precompute node's endpoint)");
  if (!o.connect.empty() && o.full_mode) throw Error("--connect needs --mode split");
  // CURVE: this node's keys, and the public key of each server it connects to (the
  // precompute node's, the state owner's); a state owner's keys are the bus server's.
  if (!o.curve_server.empty() && (o.curve_keys.empty() || o.connect.empty()))
    throw Error("--curve-server needs --curve-keys and --connect (this node's keys, the precompute node's endpoint)");
  if (!o.curve_bus.empty() && (o.curve_keys.empty() || o.subscribe.empty()))
    throw Error("--curve-bus needs --curve-keys and --subscribe (this view's keys, the state owner's endpoint)");
  if (!o.curve_allow.empty() && (o.curve_keys.empty() || o.publish.empty()))
    throw Error("--curve-allow needs --curve-keys and --publish (the state owner's keys, its bus)");
  if (!o.curve_keys.empty() && o.publish.empty() && o.curve_server.empty() && o.curve_bus.empty())
    throw Error("--curve-keys needs --curve-server (with --connect), --curve-bus (with --subscribe) or --publish");
  if (!o.connect.empty() && !o.curve_keys.empty() && o.curve_server.empty())
    throw Error("--curve-keys with --connect needs --curve-server (the precompute node's public key)");
}

InteractOptions parse_interact_options(int argc, const char* const* argv, std::ostream& help_out,
                                       const std::string& help_footer) {
  InteractOptions o;
  CLI::App app{"Renders a scene with splitray. Without --headless it opens a window of --size pixels and renders "
               "at the window's size (a resize starts a new view state).",
               "interact_node"};
  declare(app, o);
  app.footer(help_footer);
  if (!cli::parse(app, argc, argv, help_out)) {
    o.help = true;
    return o;
  }
  validate(o);
  return o;
}

}  // namespace splitray
