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
#include <backends/imgui_impl_glfw.h>
#include <backends/imgui_impl_opengl2.h>
#include <imgui.h>

#include "core/atomic_file.h"
#include "interact_node/controls.h"
#include "interact_node/display.h"
#include "interact_node/input_script.h"
#include "core/error.h"
#include "core/gbuffer.h"
#include "core/image.h"
#include "interact_node/remote.h"
#include "interact_node/session.h"
#include "interact_node/setup.h"

namespace splitray {

namespace {

std::string glfw_error;  // the last GLFW error, for the one line a failure prints

void on_glfw_error(int, const char* what) {
  glfw_error = what ? what : "unknown error";
}

// What the GLFW callbacks share with the loop: they only queue events, in window
// coordinates; the loop maps them to render pixels and hands them to Controls, the
// same way as an input script's events.
struct Input {
  std::deque<InputEvent> queue;
  glm::vec2 cursor{0.0f};
};

Input& input_of(GLFWwindow* w) {
  return *static_cast<Input*>(glfwGetWindowUserPointer(w));
}

Modifiers mods_of(int mods) {
  return {(mods & GLFW_MOD_SHIFT) != 0, (mods & GLFW_MOD_CONTROL) != 0, (mods & GLFW_MOD_ALT) != 0};
}

void on_button(GLFWwindow* w, int button, int action, int mods) {
  InputEvent e;
  if (button == GLFW_MOUSE_BUTTON_LEFT)
    e.button = MouseButton::Left;
  else if (button == GLFW_MOUSE_BUTTON_RIGHT)
    e.button = MouseButton::Right;
  else if (button == GLFW_MOUSE_BUTTON_MIDDLE)
    e.button = MouseButton::Middle;
  else
    return;
  e.kind = action == GLFW_PRESS ? InputEvent::Kind::Press : InputEvent::Kind::Release;
  e.pos = input_of(w).cursor;
  e.mods = mods_of(mods);
  input_of(w).queue.push_back(e);
}

void on_cursor(GLFWwindow* w, double x, double y) {
  Input& in = input_of(w);
  in.cursor = {static_cast<float>(x), static_cast<float>(y)};
  InputEvent e;
  e.kind = InputEvent::Kind::Move;
  e.pos = in.cursor;
  in.queue.push_back(e);
}

void on_scroll(GLFWwindow* w, double, double dy) {
  InputEvent e;
  e.kind = InputEvent::Kind::Scroll;
  e.pos = input_of(w).cursor;
  e.scroll = static_cast<float>(dy);
  input_of(w).queue.push_back(e);
}

void on_key(GLFWwindow* w, int key, int, int action, int mods) {
  if (action == GLFW_RELEASE) return;
  InputEvent e;
  e.kind = InputEvent::Kind::Key;
  e.mods = mods_of(mods);
  if (key >= GLFW_KEY_A && key <= GLFW_KEY_Z)
    e.key = static_cast<char>('a' + (key - GLFW_KEY_A));
  else if (key == GLFW_KEY_ESCAPE)
    e.key = kEscape;
  else
    return;
  // Held keys repeat for flying; the others act once per press.
  if (action == GLFW_REPEAT && std::string("wasdqe").find(e.key) == std::string::npos) return;
  input_of(w).queue.push_back(e);
}

// Events a second, counted over the last second (or since the start, if sooner).
class Rate {
 public:
  explicit Rate(std::chrono::steady_clock::time_point start) : start_(start) {}
  void tick(std::chrono::steady_clock::time_point t) {
    times_.push_back(t);
    drop(t);
  }
  double hz(std::chrono::steady_clock::time_point now) {
    drop(now);
    const double span = std::min(1.0, std::chrono::duration<double>(now - start_).count());
    return span > 0.0 ? static_cast<double>(times_.size()) / span : 0.0;
  }

 private:
  void drop(std::chrono::steady_clock::time_point now) {
    while (!times_.empty() && now - times_.front() > std::chrono::seconds(1)) times_.pop_front();
  }
  std::chrono::steady_clock::time_point start_;
  std::deque<std::chrono::steady_clock::time_point> times_;
};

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

  glfwSetErrorCallback(on_glfw_error);
  if (!glfwInit()) throw Error("cannot open a window: " + glfw_error);
  struct Terminate {
    ~Terminate() { glfwTerminate(); }
  } terminate;
  glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 2);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 1);
  GLFWwindow* window = glfwCreateWindow(o.width, o.height, "splitray", nullptr, nullptr);
  if (!window) throw Error("cannot open a window: " + glfw_error);
  glfwMakeContextCurrent(window);
  // The render is the bottleneck: show each frame as soon as it is done.
  glfwSwapInterval(0);
  Input input;
  glfwSetWindowUserPointer(window, &input);
  glfwSetMouseButtonCallback(window, on_button);
  glfwSetCursorPosCallback(window, on_cursor);
  glfwSetScrollCallback(window, on_scroll);
  glfwSetKeyCallback(window, on_key);

  // ImGui chains to the callbacks above; its windows take no input.
  IMGUI_CHECKVERSION();
  ImGui::CreateContext();
  ImGui::GetIO().IniFilename = nullptr;
  ImGui_ImplGlfw_InitForOpenGL(window, true);
  ImGui_ImplOpenGL2_Init();
  struct ImGuiDown {
    ~ImGuiDown() {
      ImGui_ImplOpenGL2_Shutdown();
      ImGui_ImplGlfw_Shutdown();
      ImGui::DestroyContext();
    }
  };
  auto imgui_down = std::make_unique<ImGuiDown>();

  int fb_w = 0, fb_h = 0;
  glfwGetFramebufferSize(window, &fb_w, &fb_h);
  fb_w = std::max(fb_w, 1);
  fb_h = std::max(fb_h, 1);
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
  double last_precompute_ms = 0.0;
  long frames = 0;
  // Since the window opened: the first frame shown, and the image refined to --max-spp.
  auto since_start = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count(); };
  double first_frame_s = -1.0, refined_s = -1.0;

  auto act = [&](WindowAction a) {
    switch (a) {
      case WindowAction::None:
        break;
      case WindowAction::SaveFrame: {
        if (frames == 0) {
          out << "no frame yet" << std::endl;
          break;
        }
        const std::string exr = next_free(save_dir, "frame_%04d.exr");
        const std::string png = exr.substr(0, exr.size() - 4) + ".png";
        write_exr(exr, session->image(), o.exr_pixel);
        write_png(png, session->image());
        out << "saved " << exr << " and " << png << std::endl;
        break;
      }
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
  // Window coordinates to render pixels (they differ where the framebuffer is scaled).
  auto to_render = [&](glm::vec2 p) {
    int ww = 1, wh = 1;
    glfwGetWindowSize(window, &ww, &wh);
    return p * glm::vec2(static_cast<float>(fb_w) / static_cast<float>(std::max(ww, 1)),
                         static_cast<float>(fb_h) / static_cast<float>(std::max(wh, 1)));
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
    if (glfwWindowShouldClose(window)) break;
    if (next_event < script.size()) {
      if (script[next_event]) input.queue.push_back(*script[next_event]);
      ++next_event;
    } else if (o.auto_exit_after_frames > 0 && frames_after_script++ >= o.auto_exit_after_frames) {
      break;
    }
    while (!input.queue.empty() && !quit) {
      InputEvent e = input.queue.front();
      input.queue.pop_front();
      e.pos = to_render(e.pos);
      act(controls.handle(e));
    }
    if (quit) break;

    int w = 0, h = 0;
    glfwGetFramebufferSize(window, &w, &h);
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
  }

  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  if (!o.window_dump.empty()) {
    // The last frame once more, read back before it is shown: what the screen had.
    draw(std::chrono::steady_clock::now());
    write_png(o.window_dump, read_back(fb_w, fb_h));
  }
  if (!o.state_out.empty()) write_file_atomically(o.state_out, controls.log_json());
  if (o.auto_exit_after_frames > 0)
    out << "window: " << frames << " frames in " << seconds << " s ("
        << (seconds > 0 ? frames / seconds : 0.0) << " Hz) at " << fb_w << "x" << fb_h << "; first frame at "
        << first_frame_s << " s, " << o.max_spp << " spp at " << refined_s << " s" << std::endl;
  display.reset();
  imgui_down.reset();
  glfwDestroyWindow(window);
  return 0;
}

}  // namespace splitray
