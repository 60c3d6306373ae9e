#include "interact_node/gl_window.h"

#include <string>

#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>
#include <backends/imgui_impl_glfw.h>
#include <backends/imgui_impl_opengl2.h>
#include <imgui.h>

#include "core/error.h"

namespace splitray {

// What the callbacks share with the loop.
struct WindowInput {
  std::deque<InputEvent> queue;
  glm::vec2 cursor{0.0f};
};

namespace {

std::string glfw_error;  // the last GLFW error, for the one line a failure prints

void on_glfw_error(int, const char* what) {
  glfw_error = what ? what : "unknown error";
}

WindowInput& input_of(GLFWwindow* w) {
  return *static_cast<WindowInput*>(glfwGetWindowUserPointer(w));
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
  WindowInput& in = input_of(w);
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

// The monitor named `which` (its GLFW name, or its index), or Error naming those there are.
GLFWmonitor* find_monitor(const std::string& which) {
  int count = 0;
  GLFWmonitor** monitors = glfwGetMonitors(&count);
  std::string names;
  for (int i = 0; i < count; ++i) {
    const char* name = glfwGetMonitorName(monitors[i]);
    if (which == std::to_string(i) || (name && which == name)) return monitors[i];
    names += (names.empty() ? "" : ", ") + std::to_string(i) + " '" + (name ? name : "") + "'";
  }
  throw Error("no monitor '" + which + "' (" + (count ? "there are: " + names : "the display has none") + ")");
}

}  // namespace

GlWindow::GlWindow(const WindowSpec& spec) : input_(std::make_unique<WindowInput>()) {
  glfwSetErrorCallback(on_glfw_error);
  if (!glfwInit()) throw Error("cannot open a window: " + glfw_error);
  try {
    glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 2);
    glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 1);
    if (spec.quad_buffer) glfwWindowHint(GLFW_STEREO, GLFW_TRUE);
    GLFWmonitor* monitor = nullptr;
    int w = spec.width, h = spec.height;
    if (spec.full_screen) {
      monitor = find_monitor(spec.monitor.empty() ? "0" : spec.monitor);
      // Borderless ("windowed full screen"): the monitor's own mode, so nothing switches.
      const GLFWvidmode* mode = glfwGetVideoMode(monitor);
      if (!mode) throw Error("cannot open a window: monitor '" + spec.monitor + "' has no video mode");
      glfwWindowHint(GLFW_RED_BITS, mode->redBits);
      glfwWindowHint(GLFW_GREEN_BITS, mode->greenBits);
      glfwWindowHint(GLFW_BLUE_BITS, mode->blueBits);
      glfwWindowHint(GLFW_REFRESH_RATE, mode->refreshRate);
      w = mode->width;
      h = mode->height;
    }
    window_ = glfwCreateWindow(w, h, spec.title.c_str(), monitor, nullptr);
    if (!window_ && spec.quad_buffer)
      throw Error("quad-buffered stereo: this display offers no stereo OpenGL visual (" + glfw_error +
                  "); use \"side-by-side\", \"top-bottom\" or \"passive\"");
    if (!window_) throw Error("cannot open a window: " + glfw_error);
  } catch (...) {
    glfwTerminate();
    throw;
  }
  glfwMakeContextCurrent(window_);
  // The render is the bottleneck: show each frame as soon as it is done.
  glfwSwapInterval(0);
  glfwSetWindowUserPointer(window_, input_.get());
  glfwSetMouseButtonCallback(window_, on_button);
  glfwSetCursorPosCallback(window_, on_cursor);
  glfwSetScrollCallback(window_, on_scroll);
  glfwSetKeyCallback(window_, on_key);

  // ImGui chains to the callbacks above; its windows take no input.
  IMGUI_CHECKVERSION();
  ImGui::CreateContext();
  ImGui::GetIO().IniFilename = nullptr;
  ImGui_ImplGlfw_InitForOpenGL(window_, true);
  ImGui_ImplOpenGL2_Init();
  imgui_ = true;
}

GlWindow::~GlWindow() {
  if (imgui_) {
    ImGui_ImplOpenGL2_Shutdown();
    ImGui_ImplGlfw_Shutdown();
    ImGui::DestroyContext();
  }
  glfwDestroyWindow(window_);
  glfwTerminate();
}

std::deque<InputEvent>& GlWindow::events() { return input_->queue; }

glm::ivec2 GlWindow::framebuffer_size() const {
  int w = 0, h = 0;
  glfwGetFramebufferSize(window_, &w, &h);
  return {w, h};
}

glm::vec2 GlWindow::to_pixels(glm::vec2 p) const {
  int ww = 1, wh = 1;
  glfwGetWindowSize(window_, &ww, &wh);
  const glm::ivec2 fb = framebuffer_size();
  return p * glm::vec2(static_cast<float>(fb.x) / static_cast<float>(std::max(ww, 1)),
                       static_cast<float>(fb.y) / static_cast<float>(std::max(wh, 1)));
}

bool GlWindow::should_close() const { return glfwWindowShouldClose(window_) != 0; }

}  // namespace splitray
