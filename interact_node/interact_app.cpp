#include "interact_node/interact_app.h"

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <memory>
#include <thread>
#include <type_traits>
#include <cctype>
#include <chrono>

#include <nlohmann/json.hpp>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include "core/atomic_file.h"
#include "core/error.h"
#include "interact_node/memory_budget.h"
#include "core/scene.h"
#include "core/scene_builders.h"
#include "core/scene_io.h"
#include "interact_node/script.h"
#include "interact_node/script_report.h"
#include "interact_node/remote.h"
#include "interact_node/session.h"
#include "interact_node/setup.h"
#include "interact_node/stop_signal.h"
#include "interact_node/timeline.h"
#include "interact_node/wall_app.h"
#include "interact_node/window.h"

namespace splitray {

namespace {

void list_objects(const SceneDesc& scene, std::ostream& out) {
  out << std::setprecision(6);
  auto vec = [&](const glm::vec3& v) { out << '[' << v.x << ' ' << v.y << ' ' << v.z << ']'; };
  for (std::size_t i = 0; i < scene.objects.size(); ++i) {
    const ObjectDesc& o = scene.objects[i];
    const Bounds b = o.world_bounds();
    out << o.name << " id=" << i << " triangles=" << o.mesh.triangle_count() << " bounds=";
    vec(b.lo);
    out << "..";
    vec(b.hi);
    out << '\n';
  }
  for (const Group& g : scene.groups) {
    out << "group " << g.name << ':';
    for (ObjectId id : g.objects) out << ' ' << scene.objects[id].name;
    out << '\n';
  }
}

// The scene, with a line for each thing of the file that could not be used.
SceneDesc load_scene_warning(const InteractOptions& o, std::ostream& log) {
  SceneDesc desc = load_scene(o.scene, o.look);
  for (const std::string& w : desc.warnings) log << "interact_node: warning: " << w << '\n';
  return desc;
}

bool have_display() {
  const char* x = std::getenv("DISPLAY");
  const char* w = std::getenv("WAYLAND_DISPLAY");
  return (x && *x) || (w && *w);
}

nlohmann::json camera_json(const Camera& c) {
  return {{"eye", {c.eye.x, c.eye.y, c.eye.z}},
          {"target", {c.target.x, c.target.y, c.target.z}},
          {"up", {c.up.x, c.up.y, c.up.z}},
          {"fov_deg", c.fov_deg}};
}

// What the frame budget chose, and its time.
void budget_json(nlohmann::json& j, const FrameStats& s) {
  if (s.budget_ms <= 0.0) return;
  j["budget_ms"] = s.budget_ms;
  j["chosen"] = s.chosen;
  // What the budget planned for a frame it chose (a warp, a reduced trace); an exact frame
  // is exact whatever it costs, and not planned.
  if (s.predicted_ms > 0.0) j["predicted_ms"] = s.predicted_ms;
  if (s.asked) {
    j["asked"] = camera_json(*s.asked);
    j["ask_ahead_ms"] = s.ask_ahead_ms;
  }
  if (s.source != protocol::Transport::Self || s.link_ms > 0.0) j["link_ms"] = s.link_ms;
  if (s.adopt_ms > 0.0) j["adopt_ms"] = s.adopt_ms;
}

nlohmann::json stats_json(int index, const FrameStats& s) {
  nlohmann::json j = {{"frame", index},
                      {"mode", mode_name(s.mode)},
                      {"source", protocol::to_string(s.source)},
                      {"spp", s.spp},
                      {"exact", s.mode == RenderMode::Refined || s.exact}};
  budget_json(j, s);
  if (s.mode == RenderMode::Coarse || s.coarse_scale > 0) {
    j["coarse_scale"] = s.coarse_scale;
    j["coarse_tiles_left"] = s.coarse_tiles_left;
    j["coarse_ms"] = s.coarse_ms;
  }
  if (s.mode == RenderMode::Refined) {
    j["full_ms"] = s.full_ms;
    if (s.refine_tiles_left > 0) j["refine_tiles_left"] = s.refine_tiles_left;
    j["rays"] = rays_json(s.full_rays);
    return j;
  }
  if (s.source != protocol::Transport::Self) j["frame_age_ms"] = s.frame_age_ms;
  if (!s.warp_refused.empty()) j["warp_refused"] = s.warp_refused;
  if (s.mode == RenderMode::Warped || s.warp.refused) {
    // How far the current camera is from the G-buffer's that a warp was (or would be) from.
    j["warp_turn_deg"] = s.warp.distance.turn_deg;
    j["warp_move"] = s.warp.distance.move;
    j["warp_fov_change_deg"] = s.warp.distance.fov_change_deg;
  }
  if (s.mode == RenderMode::Warped) {
    j["warp_why"] = s.warp_why;
    j["warp_source"] = {{"eye", {s.warp_source.eye.x, s.warp_source.eye.y, s.warp_source.eye.z}},
                        {"target", {s.warp_source.target.x, s.warp_source.target.y, s.warp_source.target.z}},
                        {"fov_deg", s.warp_source.fov_deg}};
    j["nav_scale"] = s.nav_scale;
    j["reshaded"] = s.warp.reshaded;
    j["reshade_candidates"] = s.warp.reshade_candidates;
    j["reshade_scale"] = s.warp.reshade_scale;
    j["reshade_upsampled"] = s.warp.reshade_upsampled;
    j["reshade_left"] = s.warp.reshade_left;
    j["detail_candidates"] = s.warp.detail_candidates;
    j["detail_traced"] = s.warp.detail_traced;
    j["rehit_missed"] = s.warp.rehit_missed;
    j["warp_stages_ms"] = {{"prepare", s.warp.prepare_ms}, {"splat", s.warp.splat_ms}, {"resolve", s.warp.resolve_ms},
                           {"o", s.warp.o_ms},         {"plan", s.warp.plan_ms},   {"reshade", s.warp.reshade_ms},
                           {"holes", s.warp.holes_ms}, {"finish", s.warp.finish_ms}};
    j["hole_scale"] = s.warp.hole_scale;
    j["upsampled"] = s.warp.upsampled;
    j["warp_ms"] = s.warp_ms;
    j["holes"] = s.warp.holes;
    j["retraced"] = s.warp.retraced;
    j["filled"] = s.warp.filled;
    j["cracks"] = s.warp.cracks;
    j["frames_since_precompute"] = s.frames_since_precompute;
    return j;
  }
  if (s.mode == RenderMode::Full || s.mode == RenderMode::Coarse) {
    j["full_ms"] = s.full_ms;
    j["rays"] = rays_json(s.full_rays);
    return j;
  }
  if (s.candidate) j["candidate"] = true;  // R from a speculative precompute; frame_age_ms is its age
  j["precomputed"] = s.precomputed;
  j["precompute_ms"] = s.precompute_ms;
  j["update_ms"] = s.update_ms;
  j["o_coverage"] = s.o_coverage;
  j["o_pixels"] = s.update.o_pixels;
  j["updated_pixels"] = s.update.updated_pixels;
  j["tested_pixels"] = s.update.tested_pixels;
  j["rays"] = {{"precompute", rays_json(s.precompute_rays)},
               {"o_tests", rays_json(s.update.o_tests)},
               {"retraced", rays_json(s.update.retraced)},
               {"rebuilt", s.update.rebuilt}};
  return j;
}

std::string frame_name(int i, bool png) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "frame_%04d.%s", i, png ? "png" : "exr");
  return buf;
}

bool names_an_image(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext == ".png" || ext == ".exr" || ext == ".jpg" || ext == ".jpeg";
}


void write_last_outputs(const InteractOptions& o, const Scene& scene, const Session& session) {
  if (!o.gbuffer_out.empty()) {
    if (!session.gbuffer()) throw Error("--gbuffer-out needs --mode split");
    write_gbuffer_exr(o.gbuffer_out, scene, *session.gbuffer());
  }
  if (!o.debug_out.empty()) write_image(o.debug_out, session.debug_image());
}

// A still: one frame, refined at rest to --spp samples a pixel.
int render_still(const InteractOptions& o, Scene& scene, RemoteSource* remote, std::ostream& out) {
  const bool split = !o.full_mode;
  const auto t0 = std::chrono::steady_clock::now();
  Session session(scene, o.width, o.height, o.depth, split ? RenderMode::Split : RenderMode::Full, remote);
  session.set_max_spp(o.spp);
  session.set_exposure(o.exposure);
  FrameStats first = session.render();
  int spp = 1;
  while (spp < o.spp) {
    const int next = session.render().spp;
    // Passes from a precompute node arrive in their time: wait for them, not in a spin.
    if (next == spp && remote) remote->poll(std::chrono::milliseconds(5));
    spp = next;
  }
  write_image(o.out, session.image(), o.exr_pixel);
  write_last_outputs(o, scene, session);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  out << "wrote " << o.out << ": " << o.width << "x" << o.height << ", " << spp << " spp, depth " << o.depth
      << ", " << mode_name(first.mode) << ", lights " << scene.desc().lighting;
  if (const std::string up = up_axis_note(scene.desc()); !up.empty()) out << ", " << up;
  out << ", " << std::fixed << std::setprecision(2) << seconds << " s" << std::endl;
  // A still does not wait for the precompute node: where its G-buffer had not come, say
  // that the still was traced here, not silently (the node is then no help to it).
  if (remote && first.source == protocol::Transport::Self)
    std::cerr << "interact_node: the still was traced here, not by the precompute node at " << o.connect
              << " (a still does not wait for the node's G-buffer, and it had not come; "
              << remote->counters().passes << " of its passes came from the node)" << std::endl;
  return 0;
}

// Every output's name, checked before any work: a name found wrong after the render has
// lost the render (and a glTF written under x.obj would mislead whoever opens it).
void check_output_names(const InteractOptions& o) {
  if (!o.export_scene.empty()) check_gltf_path(o.export_scene);
  if (o.headless && o.script.empty() && o.subscribe.empty() && !o.out.empty()) (void)image_format(o.out);
  if (o.headless && !o.script.empty() && names_an_image(o.out))
    throw Error("with --script, --out names a folder for the frames and stats.json, got '" + o.out +
                "' (for PNG frames add --frame-format png)");
  if (!o.gbuffer_out.empty() && image_format(o.gbuffer_out) != ImageFormat::Exr)
    throw Error(o.gbuffer_out + ": --gbuffer-out writes a multi-layer EXR: name it .exr");
  if (!o.debug_out.empty()) (void)image_format(o.debug_out);
  if (!o.window_dump.empty() && o.subscribe.empty() && image_format(o.window_dump) != ImageFormat::Png)
    throw Error(o.window_dump + ": --window-dump writes a PNG: name it .png");
  // --out, where it names a folder (a script's, the window's saves, a wall's), is made
  // now; then each file's folder exists and may be written (a wall view's --window-dump
  // is the start of its files' names, in --out or elsewhere).
  if (!o.out.empty()) {
    const bool out_is_a_file = o.headless && o.script.empty() && o.subscribe.empty() && o.publish.empty();
    if (out_is_a_file) {
      check_writable(o.out);
    } else {
      if (std::filesystem::exists(o.out) && !std::filesystem::is_directory(o.out))
        throw Error(o.out + ": --out names a folder here (for the frames and stats.json), and this is a file");
      make_output_folder(o.out);
      check_writable((std::filesystem::path(o.out) / "stats.json").string());
    }
  }
  for (const std::string* file : {&o.export_scene, &o.gbuffer_out, &o.debug_out, &o.window_dump, &o.state_out})
    if (!file->empty()) check_writable(*file);
}

// --measure-error: a frame that is not exact against the full trace of its state (its
// camera, every object where it was), on display values; null where they are equal.
class ErrorMeter {
 public:
  ErrorMeter(Scene& scene, int depth) : scene_(scene), tracer_(scene, depth) {}
  // Measures the frame of `stats` (its psnr_db) unless it says it is exact.
  // `shown` is the frame as linear radiance, or as shown (8-bit sRGB).
  template <class Shown>
  void measure(nlohmann::json& stats, const Shown& shown, const Camera& camera, const std::vector<glm::mat4>& transforms) {
    if (stats["exact"].get<bool>()) {
      ++exact_;
      return;
    }
    stats["psnr_db"] = psnr_db(shown, camera, transforms);
    if (stats["psnr_db"].is_number()) db_.push_back(stats["psnr_db"].get<double>());
  }
  // The figures of the frames measured: min, 5th percentile, median (none: none measured).
  nlohmann::json summary() const {
    nlohmann::json j{{"frames_measured", db_.size()}, {"frames_exact", exact_}};
    if (db_.empty()) return j;
    std::vector<double> db = db_;
    std::sort(db.begin(), db.end());
    j["psnr_min_db"] = db.front();
    j["psnr_p5_db"] = db[db.size() / 20];
    j["psnr_median_db"] = db[db.size() / 2];
    return j;
  }
  static std::vector<glm::mat4> transforms_of(const Scene& scene) {
    std::vector<glm::mat4> t;
    for (ObjectId id = 0; id < scene.object_count(); ++id) t.push_back(scene.transform(id));
    return t;
  }

 private:
  static int width_of(const Image& i) { return i.width(); }
  static int height_of(const Image& i) { return i.height(); }
  static int width_of(const Image8& i) { return i.width; }
  static int height_of(const Image8& i) { return i.height; }
  template <class Shown>
  nlohmann::json psnr_db(const Shown& shown, const Camera& camera, const std::vector<glm::mat4>& transforms) {
    const std::vector<glm::mat4> now = transforms_of(scene_);
    set_transforms(transforms);
    scene_.set_eye(camera.eye);
    if (reference_.width() != width_of(shown) || reference_.height() != height_of(shown))
      reference_ = Image(width_of(shown), height_of(shown));
    tracer_.render(camera, reference_);
    set_transforms(now);
    double db;
    if constexpr (std::is_same_v<Shown, Image>)
      db = psnr(shown, reference_);
    else
      db = psnr(shown, to_srgb8(reference_));
    if (!std::isfinite(db)) return nullptr;
    return db;
  }
  void set_transforms(const std::vector<glm::mat4>& t) {
    for (ObjectId id = 0; id < t.size(); ++id)
      if (scene_.transform(id) != t[id]) scene_.set_transform(id, t[id]);
  }
  Scene& scene_;
  Tracer tracer_;
  Image reference_;
  std::vector<double> db_;
  std::size_t exact_ = 0;
};

// The members that end a script's stats.json: how it stopped (a signal), the link's
// counters; then written into place.
// A run that ends as planned says so in one line: frames, their modes, time, where.
void finish_report(ScriptReport& report, nlohmann::json tail, const InteractOptions& o, std::size_t planned,
                   RemoteSource* remote, double seconds, std::ostream& out) {
  const bool stopped = stop_requested();
  if (stopped) {
    tail["stopped"] = {{"by", stop_signal_name()}, {"frames_planned", planned}};
    std::cerr << "interact_node: stopped by " << stop_signal_name() << " after " << report.frames() << " of "
              << planned << " frames; " << o.out << " has them" << std::endl;
  }
  if (remote) {
    nlohmann::json link = link_report(*remote);
    link["endpoint"] = o.connect;
    link["shm"] = o.shm;
    tail["link"] = link;
  }
  report.finish(tail);
  if (stopped) return;
  const double frames = static_cast<double>(report.frames());
  out << "script: " << report.frames() << " frames (" << report.modes() << ") in " << std::fixed
      << std::setprecision(2) << seconds << " s, " << std::setprecision(1) << (seconds > 0.0 ? frames / seconds : 0.0)
      << " Hz" << (o.connect.empty() ? "" : ", R from " + o.connect) << "; " << (o.stats_only ? "" : "frames and ")
      << "stats.json in " << o.out << std::endl;
}

// A script in real time (--realtime): frames are shown at most at the target rate, each
// rendered for the state at its own start time; they are kept and written after the run
// (writing takes none of its time), measured first with --measure-error.
void run_realtime(const InteractOptions& o, const std::string& script, std::size_t planned, Scene& scene,
                  Session& session, RemoteSource* remote, std::ostream& out) {
  make_output_folder(o.out);
  std::error_code ec;
  const std::string stats_path = (std::filesystem::path(o.out) / "stats.json").string();
  std::filesystem::remove(stats_path, ec);
  const double hz = target_hz(o);
  const double step_ms = 1000.0 / (hz > 0.0 ? hz : kDefaultTargetHz);
  ScriptReport report(stats_path, {{"scene", o.scene}, {"width", o.width}, {"height", o.height}, {"depth", o.depth},
                                   {"realtime", true}, {"target_hz", hz}});
  struct Shown {
    Image image;   // as rendered, for EXR frames
    Image8 shown;  // as a window shows it (8-bit sRGB), for PNG frames and the error
    Camera camera;
    std::vector<glm::mat4> transforms;
    nlohmann::json stats;
  };
  std::vector<Shown> shown;
  const bool keep = !o.stats_only || o.measure_error;
  // A frame kept as shown is a quarter of the memory and of the copying, and the error is
  // measured on display values anyway; EXR frames keep the linear values.
  const bool keep_linear = !o.stats_only && !o.frame_png;
  const SrgbEncoder encode;
  auto as_shown = [&](const Image& image) {
    Image8 out{image.width(), image.height(), std::vector<std::uint8_t>(3 * image.pixels().size())};
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, image.pixels().size(), 16384), [&](const auto& r) {
      for (std::size_t i = r.begin(); i != r.end(); ++i) {
        const glm::vec3& p = image.pixels()[i];
        out.rgb[3 * i] = encode(p.x);
        out.rgb[3 * i + 1] = encode(p.y);
        out.rgb[3 * i + 2] = encode(p.z);
      }
    });
    return out;
  };
  Ema present(0.0);
  stop_on_signals();
  Timeline timeline(session, step_ms);
  const auto start = std::chrono::steady_clock::now();
  auto elapsed_ms = [&] { return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count(); };
  // One frame shown: the state at its start, rendered; then the rest of its slot at the
  // target rate, the precompute node's frames read meanwhile.
  auto show = [&](double t) {
    timeline.advance(t);
    const auto frame_start = std::chrono::steady_clock::now();
    const FrameStats s = session.render();
    const double render_ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - frame_start).count();
    nlohmann::json j = stats_json(static_cast<int>(shown.size()), s);
    j["t_ms"] = t;
    j["render_ms"] = render_ms;
    j["camera"] = camera_json(session.camera());
    // Keeping the frame is this run's presenting it (a window uploads it): its time comes
    // off the budget's plan as a window's does.
    const auto keep_start = std::chrono::steady_clock::now();
    shown.push_back({keep && keep_linear ? session.image() : Image(),
                     keep && !keep_linear ? as_shown(session.image()) : Image8{}, session.camera(),
                     o.measure_error ? ErrorMeter::transforms_of(scene) : std::vector<glm::mat4>{}, std::move(j)});
    present.add(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - keep_start).count());
    session.set_present_ms(present.value());
    if (hz > 0.0)
      for (double left = t + step_ms - elapsed_ms(); left > 0.0 && !stop_requested(); left = t + step_ms - elapsed_ms()) {
        const auto wait = std::chrono::milliseconds(std::max(1, static_cast<int>(std::min(left, 5.0))));
        if (remote)
          remote->poll(wait);
        else
          std::this_thread::sleep_for(wait);
      }
  };
  for_each_script_frame(script, o.script, scene.desc(), scene.desc().camera, [&](std::size_t, const ScriptFrame& f) {
    timeline.next(f);
    for (double t = elapsed_ms(); t < timeline.until_ms() && !stop_requested(); t = elapsed_ms()) show(t);
    if (stop_requested()) return false;
    timeline.arrive();
    return true;
  });
  if (!stop_requested()) show(elapsed_ms());  // the script's last state
  const double run_ms = elapsed_ms();
  // Written (and measured) after the run.
  std::unique_ptr<ErrorMeter> meter;
  if (o.measure_error) meter = std::make_unique<ErrorMeter>(scene, o.depth);
  for (std::size_t i = 0; i < shown.size(); ++i) {
    Shown& f = shown[i];
    if (meter) {
      if (keep_linear)
        meter->measure(f.stats, f.image, f.camera, f.transforms);
      else
        meter->measure(f.stats, f.shown, f.camera, f.transforms);
    }
    const std::string path = (std::filesystem::path(o.out) / frame_name(static_cast<int>(i), o.frame_png)).string();
    if (!o.stats_only) {
      if (keep_linear)
        write_image(path, f.image, o.exr_pixel);
      else
        write_png(path, f.shown);
    }
    report.add_frame(f.stats);
    f.image = Image();
    f.shown = Image8{};
  }
  if (report.frames() > 0) write_last_outputs(o, scene, session);
  nlohmann::json tail = {{"run_ms", run_ms},
                         {"frames_shown", shown.size()},
                         {"rate_hz", run_ms > 0.0 ? 1000.0 * static_cast<double>(shown.size()) / run_ms : 0.0}};
  if (meter) tail["error"] = meter->summary();
  finish_report(report, std::move(tail), o, planned, remote, run_ms / 1000.0, out);
}

// A script's frames, each written whole as it is done, and stats.json streamed beside
// them. SIGINT or SIGTERM stops it at the next frame boundary with what was done written.
void run_script(const InteractOptions& o, const std::string& script, std::size_t planned, Scene& scene,
                Session& session, RemoteSource* remote, std::ostream& out) {
  std::unique_ptr<ErrorMeter> meter;
  if (o.measure_error) meter = std::make_unique<ErrorMeter>(scene, o.depth);
  make_output_folder(o.out);
  std::error_code ec;
  // A stats.json in the folder is this run's or none: an earlier run's would describe frames
  // that this one may be replacing.
  const std::string stats_path = (std::filesystem::path(o.out) / "stats.json").string();
  std::filesystem::remove(stats_path, ec);
  ScriptReport report(stats_path, {{"scene", o.scene}, {"width", o.width}, {"height", o.height}, {"depth", o.depth}});
  stop_on_signals();
  const auto script_start = std::chrono::steady_clock::now();
  // The script is parsed again as it runs, a frame at a time (it was checked whole before).
  for_each_script_frame(script, o.script, scene.desc(), scene.desc().camera, [&](std::size_t i, const ScriptFrame& f) {
    if (stop_requested()) return false;
    const auto start = std::chrono::steady_clock::now();
    session.apply(f);
    const FrameStats s = session.render();
    const double render_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    // An interactive pace: the precompute node's frames arrive while the frame is shown.
    for (auto left = std::chrono::milliseconds(o.min_frame_ms) - (std::chrono::steady_clock::now() - start);
         left > std::chrono::milliseconds(0) && !stop_requested();
         left = std::chrono::milliseconds(o.min_frame_ms) - (std::chrono::steady_clock::now() - start)) {
      const auto wait = std::chrono::duration_cast<std::chrono::milliseconds>(left);
      if (remote)
        remote->poll(std::min(wait, std::chrono::milliseconds(5)));
      else
        std::this_thread::sleep_for(std::min(wait, std::chrono::milliseconds(20)));
    }
    if (!o.stats_only)
      write_image((std::filesystem::path(o.out) / frame_name(static_cast<int>(i), o.frame_png)).string(),
                  session.image(), o.exr_pixel);
    nlohmann::json j = stats_json(static_cast<int>(i), s);
    // When the frame began, since the script's start, and how long its render took.
    j["start_ms"] = std::chrono::duration<double, std::milli>(start - script_start).count();
    j["render_ms"] = render_ms;
    if (meter) meter->measure(j, session.image(), session.camera(), ErrorMeter::transforms_of(scene));
    report.add_frame(j);
    return !stop_requested();
  });
  if (report.frames() > 0) write_last_outputs(o, scene, session);
  nlohmann::json tail = nlohmann::json::object();
  if (meter) tail["error"] = meter->summary();
  finish_report(report, std::move(tail), o, planned, remote,
                std::chrono::duration<double>(std::chrono::steady_clock::now() - script_start).count(), out);
}

}  // namespace

int run_interact(const InteractOptions& o, std::ostream& out) {
  check_output_names(o);
  std::unique_ptr<tbb::global_control> threads;
  if (o.threads > 0)
    threads = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, o.threads);

  if (!o.publish.empty() || !o.subscribe.empty()) {
    Scene scene(load_scene_warning(o, std::cerr));
    if (!o.publish.empty()) return run_wall_owner(o, scene, std::cerr);
    if (o.headless) return run_wall_view(o, scene, std::cerr);
    if (!have_display()) throw Error("no display found (DISPLAY is not set); a wall's view runs with --headless --out DIR");
    return run_wall_window(o, scene, std::cerr);
  }
  if (!o.headless && !o.list_objects && o.export_scene.empty() && !have_display())
    throw Error("no display found (DISPLAY is not set); run with --headless --out FILE");
  if (!o.list_objects && o.export_scene.empty())
    check_render_memory(o.width, o.height, o.depth, !o.full_mode, o.max_memory_mib);

  SceneDesc desc = load_scene_warning(o, std::cerr);
  desc.camera = start_camera(o, desc);
  if (o.list_objects) {
    list_objects(desc, out);
    return 0;
  }
  if (!o.export_scene.empty()) {
    write_gltf(desc, o.export_scene);
    return 0;
  }

  // The whole script is checked before any work, and none of it kept (it may be long).
  std::string script;
  std::size_t planned = 0;
  if (!o.script.empty()) {
    script = read_script(o.script);
    const double hz = target_hz(o) > 0.0 ? target_hz(o) : kDefaultTargetHz;
    double until_ms = 0.0;
    planned = for_each_script_frame(script, o.script, desc, desc.camera, [&](std::size_t i, const ScriptFrame& f) {
      if (f.head)
        throw Error(o.script + ": frame " + std::to_string(i) + ": 'head' moves a projection wall's head; it needs --wall");
      until_ms = f.t_ms.value_or(until_ms + 1000.0 / hz);
      return true;
    });
    // In real time the frames shown are kept until the run ends: at most one a target
    // rate's interval, each an image of the size.
    if (o.realtime && (!o.stats_only || o.measure_error)) {
      const double frames = until_ms / 1000.0 * hz + 2.0;
      const double per_pixel = !o.stats_only && !o.frame_png ? sizeof(glm::vec3) : 3.0;  // as run_realtime keeps them
      const double bytes = frames * static_cast<double>(o.width) * o.height * per_pixel +
                           static_cast<double>(estimate_render_bytes(o.width, o.height, o.depth, !o.full_mode));
      const double bound = o.max_memory_mib > 0 ? static_cast<double>(o.max_memory_mib) * 1048576.0
                                                : static_cast<double>(default_memory_bound());
      if (bytes > bound)
        throw Error(o.script + ": in real time, " + std::to_string(static_cast<long>(frames)) + " frames of " +
                    std::to_string(o.width) + "x" + std::to_string(o.height) + " kept until the run ends take about " +
                    std::to_string(static_cast<long>(bytes / 1048576.0)) + " MiB, over the bound of " +
                    std::to_string(static_cast<long>(bound / 1048576.0)) +
                    " MiB (--max-memory; --stats-only keeps none)");
    }
  }
  Scene scene(std::move(desc));
  const std::unique_ptr<RemoteSource> remote = connect_remote(remote_config(o), scene, std::cerr);
  if (!o.headless) return run_window(o, scene, remote.get(), out);
  if (o.script.empty()) return render_still(o, scene, remote.get(), out);
  const std::unique_ptr<Session> session = make_session(o, scene, o.width, o.height, remote.get());
  if (o.realtime)
    run_realtime(o, script, planned, scene, *session, remote.get(), out);
  else
    run_script(o, script, planned, scene, *session, remote.get(), out);
  return 0;
}

}  // namespace splitray
