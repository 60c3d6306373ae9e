#include "interact_node/window.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <iostream>
#include <memory>
#include <sstream>

#define GLFW_INCLUDE_NONE
#include <GL/gl.h>
#include <GLFW/glfw3.h>

#include "core/atomic_file.h"
#include "interact_node/controls.h"
#include "interact_node/display.h"
#include "interact_node/gl_window.h"
#include "interact_node/input_script.h"
#include "core/error.h"
#include "core/gbuffer.h"
#include "core/image.h"
#include "interact_node/remote.h"
#include "interact_node/session.h"
#include "interact_node/setup.h"

namespace splitray {

namespace {

std::string next_free(const std::filesystem::path& dir, const char* pattern) {
  for (int i = 0;; ++i) {
    char name[64];
    std::snprintf(name, sizeof name, pattern, i);
    const auto p = dir / name;
    if (!std::filesystem::exists(p)) return p.string();
  }
}

std::string link_of(const InteractOptions& o) {
  if (o.connect.empty()) return "embedded";
  return o.shm.empty() ? o.connect : o.connect + " + shm " + o.shm;
}

}  // namespace

int run_window(const InteractOptions& o, Scene& scene, RemoteSource* remote, std::ostream& out) {
  std::vector<std::optional<InputEvent>> script;
  if (!o.input_script.empty()) script = load_input_script(o.input_script);
  const std::filesystem::path save_dir =
      o.out.empty() ? std::filesystem::path(".") : std::filesystem::path(o.out);
  if (!o.out.empty()) make_output_folder(o.out);

  GlWindow gl({.width = o.width, .height = o.height});
  GLFWwindow* window = gl.glfw();
  std::deque<InputEvent>& queue = gl.events();

  int fb_w = std::max(gl.framebuffer_size().x, 1), fb_h = std::max(gl.framebuffer_size().y, 1);
  // The render size is the framebuffer's: one traced pixel per screen pixel.
  auto session = make_session(o, scene, fb_w, fb_h, remote);
  Controls controls(scene, *session, fb_w, fb_h);
  auto display = std::make_unique<Display>();
  bool show_help = false;
  bool quit = false;
  std::size_t next_event = 0;
  long frames_after_script = 0;
  const auto t_start = std::chrono::steady_clock::now();
  Rate render_rate(t_start), precompute_rate(t_start);
  FrameStats last;
  Ema present(0.0);  // the time each frame takes to be shown
  double last_precompute_ms = 0.0;
  long frames = 0;
  // Since the window opened: the first frame shown, and the image refined to --max-spp.
  auto since_start = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count(); };
  double first_frame_s = -1.0, refined_s = -1.0;

  bool save_pending = false;
  auto is_final = [](const FrameStats& f) { return f.exact || f.mode == RenderMode::Refined; };
  auto save_image = [&] {
    const std::string exr = next_free(save_dir, "frame_%04d.exr");
    const std::string png = exr.substr(0, exr.size() - 4) + ".png";
    write_exr(exr, session->image(), o.exr_pixel);
    write_png(png, session->image());
    out << "saved " << exr << " and " << png << (is_final(last) ? "" : " (approximate: no exact frame came)")
        << std::endl;
    save_pending = false;
  };
  auto save_if_final = [&] {
    if (save_pending && frames > 0 && is_final(last)) save_image();
  };

  auto act = [&](WindowAction a) {
    switch (a) {
      case WindowAction::None:
        break;
      case WindowAction::SaveFrame:
        // The image saved is the exact one of the state shown: while the frame on screen
        // is approximate (warped, coarse, at a navigation scale), the save waits for it.
        save_pending = true;
        if (frames == 0 || !is_final(last)) out << "saving the next exact frame" << std::endl;
        save_if_final();
        break;
      case WindowAction::SaveGBuffer:
        if (frames == 0 || !session->gbuffer()) {
          out << "no G-buffer: this frame was traced fully (--mode full, or R not received yet)" << std::endl;
        } else {
          const std::string path = next_free(save_dir, "gbuffer_%04d.exr");
          write_gbuffer_exr(path, scene, *session->gbuffer());
          out << "saved " << path << std::endl;
        }
        break;
      case WindowAction::ShowHelp:
        show_help = !show_help;
        out << window_controls_help() << std::flush;
        break;
      case WindowAction::Quit:
        quit = true;
        break;
    }
  };
  // The image, the highlight and the text, into the back buffer.
  auto draw = [&](std::chrono::steady_clock::time_point now) {
    display->draw(fb_w, fb_h);
    if (!o.overlay) return;
    OverlayText t;
    t.interaction_hz = render_rate.hz(now);
    t.width = fb_w;
    t.height = fb_h;
    t.last = last;
    t.max_spp = o.max_spp;
    t.lighting = scene.desc().lighting;
    t.up_note = up_axis_note(scene.desc());
    t.depth = o.depth;
    t.show_precompute = !o.full_mode && o.connect.empty();
    t.precompute_ms = last_precompute_ms;
    t.precompute_hz = precompute_rate.hz(now);
    for (ObjectId id : session->selection())
      t.selection += (t.selection.empty() ? "" : ", ") + scene.object(id).name;
    t.link = link_of(o);
    t.show_help = show_help;
    draw_overlay(t);
  };

  while (!quit) {
    glfwPollEvents();
    if (gl.should_close()) break;
    if (next_event < script.size()) {
      if (script[next_event]) queue.push_back(*script[next_event]);
      ++next_event;
    } else if (o.auto_exit_after_frames > 0 && frames_after_script++ >= o.auto_exit_after_frames) {
      break;
    }
    while (!queue.empty() && !quit) {
      InputEvent e = queue.front();
      queue.pop_front();
      e.pos = gl.to_pixels(e.pos);
      act(controls.handle(e));
    }
    if (quit) break;

    const int w = gl.framebuffer_size().x, h = gl.framebuffer_size().y;
    if (w <= 0 || h <= 0) {  // minimised: nothing to show
      glfwWaitEventsTimeout(0.1);
      continue;
    }
    if (w != fb_w || h != fb_h) {
      // A new size is a new view state: a new Session that carries the camera and O.
      auto next = make_session(o, scene, w, h, remote);
      next->set_camera(session->camera());
      next->select(session->selection());
      session = std::move(next);
      fb_w = w;
      fb_h = h;
      controls.set_session(*session, fb_w, fb_h);
    }

    last = session->render();
    ++frames;
    save_if_final();
    if (frames == 1) first_frame_s = since_start();
    if (last.spp >= o.max_spp && refined_s < 0.0) refined_s = since_start();
    if (last.mode != RenderMode::Refined) refined_s = -1.0;
    // At rest and refined fully: nothing to trace until an event comes.
    if (last.refined_fully && next_event >= script.size()) glfwWaitEventsTimeout(0.02);
    const auto now = std::chrono::steady_clock::now();
    render_rate.tick(now);
    if (last.precomputed) {
      precompute_rate.tick(now);
      last_precompute_ms = last.precompute_ms;
    }
    display->set_image(session->image());
    if (o.overlay)
      display->set_highlight(controls.selection_mask(), fb_w, fb_h);
    else
      display->clear_highlight();

    draw(now);
    glfwSwapBuffers(window);
    // Presenting is part of the frame: the budget plans the render for what is left.
    const double present_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - now).count();
    present.add(present_ms);
    session->set_present_ms(present.value());
  }

  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  if (save_pending && frames > 0) save_image();  // asked for and never exact: what was shown, said so
  // Each output on its own: one that fails does not keep the others from being written.
  std::vector<std::string> failed;
  auto write_output = [&](auto&& write) {
    try {
      write();
    } catch (const Error& e) {
      failed.push_back(e.what());
    }
  };
  if (!o.state_out.empty()) write_output([&] { write_file_atomically(o.state_out, controls.log_json()); });
  if (!o.window_dump.empty()) {
    // The last frame once more, read back before it is shown: what the screen had.
    draw(std::chrono::steady_clock::now());
    write_output([&] { write_png(o.window_dump, read_back(fb_w, fb_h)); });
  }
  if (o.auto_exit_after_frames > 0) {
    out << "window: " << frames << " frames in " << seconds << " s (" << (seconds > 0 ? frames / seconds : 0.0)
        << " Hz) at " << fb_w << "x" << fb_h << "; first frame at " << first_frame_s << " s, ";
    if (refined_s >= 0.0)
      out << o.max_spp << " spp at " << refined_s << " s" << std::endl;
    else
      out << o.max_spp << " spp not reached (the last frame had " << last.spp << ")" << std::endl;
  }
  display.reset();
  if (failed.empty()) return 0;
  for (std::size_t i = 1; i < failed.size(); ++i) std::cerr << "interact_node: " << failed[i] << std::endl;
  throw Error(failed.front());
}

}  // namespace splitray
