#include "interact_node/window.h"

#include <algorithm>
#include <array>
#include <bit>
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
#include <tbb/parallel_for.h>

#include "core/atomic_file.h"
#include "interact_node/controls.h"
#include "core/error.h"
#include "core/gbuffer.h"
#include "core/image.h"
#include "interact_node/remote.h"
#include "interact_node/session.h"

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

// Linear to sRGB 8-bit, exactly as to_srgb8 rounds, but fast enough for every frame:
// the smallest value of each code (found once by bisection on to_srgb8 itself), and a
// table over a float's top 16 bits that starts the search one code short at most.
class SrgbEncoder {
 public:
  SrgbEncoder() {
    auto code_of = [](float v) { return to_srgb8(Image(1, 1, glm::vec3(v))).rgb[0]; };
    // Non-negative floats order as their bit patterns do.
    threshold_[0] = 0.0f;
    for (int k = 1; k < 256; ++k) {
      std::uint32_t lo = 0, hi = std::bit_cast<std::uint32_t>(1.0f);
      while (lo < hi) {
        const std::uint32_t mid = lo + (hi - lo) / 2;
        if (code_of(std::bit_cast<float>(mid)) >= k)
          hi = mid;
        else
          lo = mid + 1;
      }
      threshold_[k] = std::bit_cast<float>(lo);
    }
    for (std::uint32_t i = 0; i < table_.size(); ++i) {
      const float v = std::bit_cast<float>(i << 16);  // the bucket's smallest value
      table_[i] = static_cast<std::uint8_t>(slow(v));
    }
  }

  std::uint8_t operator()(float v) const {
    if (!(v > 0.0f)) return 0;  // negative, zero, NaN
    if (v >= 1.0f) return 255;
    int code = table_[std::bit_cast<std::uint32_t>(v) >> 16];
    while (code < 255 && v >= threshold_[code + 1]) ++code;
    return static_cast<std::uint8_t>(code);
  }

 private:
  int slow(float v) const {
    int code = 0;
    while (code < 255 && v >= threshold_[code + 1]) ++code;
    return code;
  }
  std::array<float, 256> threshold_{};
  std::array<std::uint8_t, (std::bit_cast<std::uint32_t>(1.0f) >> 16) + 1> table_{};
};

// The frame as the screen shows it: sRGB texture, the highlight on top (outline and a
// light tint of the selection's pixels, only over their bounding box), both drawn one
// texel per pixel.
class Display {
 public:
  Display() {
    glGenTextures(2, tex_);
    for (GLuint t : tex_) {
      glBindTexture(GL_TEXTURE_2D, t);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
    }
  }
  ~Display() { glDeleteTextures(2, tex_); }

  void set_image(const Image& image) {
    width_ = image.width();
    height_ = image.height();
    rgba_.resize(static_cast<std::size_t>(width_) * height_ * 4);
    const glm::vec3* src = image.pixels().data();
    tbb::parallel_for(0, height_, [&](int y) {
      for (int x = 0; x < width_; ++x) {
        const std::size_t i = static_cast<std::size_t>(y) * width_ + x;
        rgba_[i * 4 + 0] = encode_(src[i].x);
        rgba_[i * 4 + 1] = encode_(src[i].y);
        rgba_[i * 4 + 2] = encode_(src[i].z);
        rgba_[i * 4 + 3] = 255;
      }
    });
    upload(tex_[0], width_, height_, rgba_.data(), image_size_);
  }

  void set_highlight(const std::vector<std::uint8_t>& mask, int width, int height) {
    int x0 = width, y0 = height, x1 = -1, y1 = -1;
    for (int y = 0; y < height; ++y)
      for (int x = 0; x < width; ++x)
        if (mask[static_cast<std::size_t>(y) * width + x]) {
          x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, y), y1 = std::max(y1, y);
        }
    has_highlight_ = x1 >= 0;
    if (!has_highlight_) return;
    box_ = {x0, y0, x1 + 1, y1 + 1};
    const int bw = box_[2] - box_[0], bh = box_[3] - box_[1];
    std::vector<std::uint8_t> rgba(static_cast<std::size_t>(bw) * bh * 4, 0);
    auto at = [&](int x, int y) {
      return x >= 0 && y >= 0 && x < width && y < height && mask[static_cast<std::size_t>(y) * width + x];
    };
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        if (!at(x, y)) continue;
        const bool edge = !at(x - 1, y) || !at(x + 1, y) || !at(x, y - 1) || !at(x, y + 1);
        std::uint8_t* p = &rgba[(static_cast<std::size_t>(y - y0) * bw + (x - x0)) * 4];
        p[0] = 255;
        p[1] = 150;
        p[2] = 20;
        p[3] = edge ? 255 : 50;
      }
    upload(tex_[1], bw, bh, rgba.data(), highlight_size_);
  }

  void draw(int fb_width, int fb_height) const {
    glViewport(0, 0, fb_width, fb_height);
    glClearColor(0.0f, 0.0f, 0.0f, 1.0f);
    glClear(GL_COLOR_BUFFER_BIT);
    glMatrixMode(GL_PROJECTION);
    glLoadIdentity();
    glOrtho(0.0, fb_width, fb_height, 0.0, -1.0, 1.0);  // pixels, y down as the image's rows
    glMatrixMode(GL_MODELVIEW);
    glLoadIdentity();
    glEnable(GL_TEXTURE_2D);
    glTexEnvi(GL_TEXTURE_ENV, GL_TEXTURE_ENV_MODE, GL_REPLACE);
    glDisable(GL_BLEND);
    quad(tex_[0], 0, 0, static_cast<float>(width_), static_cast<float>(height_));
    if (has_highlight_) {
      glEnable(GL_BLEND);
      glBlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
      quad(tex_[1], static_cast<float>(box_[0]), static_cast<float>(box_[1]), static_cast<float>(box_[2]),
           static_cast<float>(box_[3]));
      glDisable(GL_BLEND);
    }
    glDisable(GL_TEXTURE_2D);
  }

  void clear_highlight() { has_highlight_ = false; }

 private:
  // RGBA: the format the GL takes without converting. Reallocates only on a new size.
  static void upload(GLuint tex, int w, int h, const void* data, glm::ivec2& size) {
    glBindTexture(GL_TEXTURE_2D, tex);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 4);
    if (size != glm::ivec2(w, h)) {
      glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA8, w, h, 0, GL_RGBA, GL_UNSIGNED_BYTE, data);
      size = {w, h};
    } else {
      glTexSubImage2D(GL_TEXTURE_2D, 0, 0, 0, w, h, GL_RGBA, GL_UNSIGNED_BYTE, data);
    }
  }
  static void quad(GLuint tex, float x0, float y0, float x1, float y1) {
    glBindTexture(GL_TEXTURE_2D, tex);
    glBegin(GL_QUADS);
    glTexCoord2f(0, 0), glVertex2f(x0, y0);
    glTexCoord2f(1, 0), glVertex2f(x1, y0);
    glTexCoord2f(1, 1), glVertex2f(x1, y1);
    glTexCoord2f(0, 1), glVertex2f(x0, y1);
    glEnd();
  }

  SrgbEncoder encode_;
  std::vector<std::uint8_t> rgba_;
  GLuint tex_[2] = {0, 0};
  int width_ = 0, height_ = 0;
  glm::ivec2 image_size_{0}, highlight_size_{0};
  std::array<int, 4> box_{};
  bool has_highlight_ = false;
};

// The back buffer, rows top to bottom.
Image8 read_back(int width, int height) {
  Image8 img;
  img.width = width;
  img.height = height;
  img.rgb.resize(static_cast<std::size_t>(width) * height * 3);
  std::vector<std::uint8_t> rows(img.rgb.size());
  glReadBuffer(GL_BACK);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, width, height, GL_RGB, GL_UNSIGNED_BYTE, rows.data());
  const std::size_t row = static_cast<std::size_t>(width) * 3;
  for (int y = 0; y < height; ++y)
    std::copy_n(rows.data() + (height - 1 - y) * row, row,
                img.rgb.data() + static_cast<std::size_t>(y) * row);
  return img;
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
  if (!o.out.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(save_dir, ec);
    if (!std::filesystem::is_directory(save_dir)) throw Error(o.out + ": cannot create the output folder");
  }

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

  const RenderMode mode = o.full_mode ? RenderMode::Full : RenderMode::Split;
  int fb_w = 0, fb_h = 0;
  glfwGetFramebufferSize(window, &fb_w, &fb_h);
  fb_w = std::max(fb_w, 1);
  fb_h = std::max(fb_h, 1);
  // The render size is the framebuffer's: one traced pixel per screen pixel.
  auto make_session = [&](int w, int h) {
    auto s = std::make_unique<Session>(scene, w, h, o.depth, mode, remote);
    s->set_frames_per_precompute(o.frames_per_precompute);
    s->set_warp_budget(o.warp_budget);
    s->set_max_spp(o.max_spp);
    s->set_exposure(o.exposure);
    return s;
  };
  auto session = make_session(fb_w, fb_h);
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
    if (o.overlay) {
      ImGui_ImplOpenGL2_NewFrame();
      ImGui_ImplGlfw_NewFrame();
      ImGui::NewFrame();
      ImGui::SetNextWindowPos(ImVec2(8, 8));
      ImGui::SetNextWindowBgAlpha(0.55f);
      const ImGuiWindowFlags flags = ImGuiWindowFlags_NoDecoration | ImGuiWindowFlags_NoInputs |
                                     ImGuiWindowFlags_AlwaysAutoResize | ImGuiWindowFlags_NoSavedSettings |
                                     ImGuiWindowFlags_NoFocusOnAppearing | ImGuiWindowFlags_NoNav;
      ImGui::Begin("stats", nullptr, flags);
      ImGui::Text("interaction %.1f Hz, %d x %d", render_rate.hz(now), fb_w, fb_h);
      // The frame's mode and where R came from; a full frame in split mode means R for
      // this state has not arrived yet (or the frame had to be traced here).
      const char* mode = mode_name(last.mode);
      if (last.source == "self")
        ImGui::Text("mode %s, R: self", mode);
      else
        ImGui::Text("mode %s, R: %s%s, age %.0f ms", mode, last.source.c_str(),
                    last.candidate ? " (candidate)" : "", last.frame_age_ms);
      if (last.mode == RenderMode::Split)
        ImGui::Text("update %.1f ms, O covers %.1f%%", last.update_ms, 100.0 * last.o_coverage);
      else if (last.mode == RenderMode::Full)
        ImGui::Text("full trace %.1f ms", last.full_ms);
      else if (last.mode == RenderMode::Refined)
        ImGui::Text("%s %d/%d spp", last.refined_fully ? "refined" : "refining", last.spp, o.max_spp);
      else
        ImGui::Text("warp %.1f ms", last.warp_ms);
      ImGui::Text("lights: %s, depth %d", scene.desc().lighting.c_str(), o.depth);
      if (!o.full_mode && o.connect.empty())
        ImGui::Text("precompute %.1f ms, %.1f /s", last_precompute_ms, precompute_rate.hz(now));
      std::string names;
      for (ObjectId id : session->selection()) names += (names.empty() ? "" : ", ") + scene.object(id).name;
      ImGui::Text("selection: %s", names.empty() ? "none" : names.c_str());
      ImGui::Text("link: %s", link_of(o).c_str());
      ImGui::TextDisabled("h: controls");
      const float below = ImGui::GetWindowPos().y + ImGui::GetWindowSize().y + 8.0f;
      ImGui::End();
      if (show_help) {
        ImGui::SetNextWindowPos(ImVec2(8, below), ImGuiCond_Always);
        ImGui::SetNextWindowBgAlpha(0.7f);
        ImGui::Begin("controls", nullptr, flags);
        ImGui::TextUnformatted(window_controls_help());
        ImGui::End();
      }
      ImGui::Render();
      ImGui_ImplOpenGL2_RenderDrawData(ImGui::GetDrawData());
    }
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
      auto next = make_session(w, h);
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
