// A GLFW window with an OpenGL 2.1 context and ImGui on it: what the interactive window
// and a wall's view show their frames in. Its input callbacks only queue events, in window
// coordinates, for the loop to take (the same InputEvent an input script makes).
#pragma once

#include <deque>
#include <memory>
#include <string>

#include <glm/glm.hpp>

#include "interact_node/controls.h"

struct GLFWwindow;

namespace splitray {

struct WindowInput;

struct WindowSpec {
  int width = 1280, height = 720;  // windowed
  // Full screen (borderless, at the monitor's pixel size) on this monitor: a GLFW monitor
  // name or an index ("0" the primary); "" for a window of width x height.
  std::string monitor;
  bool full_screen = false;
  bool quad_buffer = false;  // a stereo visual: left and right back buffers
  std::string title = "splitray";
};

class GlWindow {
 public:
  // Throws splitray::Error in one line if no window can be opened, the monitor is not
  // there (naming the ones that are), or the display offers no stereo visual.
  explicit GlWindow(const WindowSpec& spec);
  ~GlWindow();
  GlWindow(const GlWindow&) = delete;
  GlWindow& operator=(const GlWindow&) = delete;

  GLFWwindow* glfw() const { return window_; }
  // Events since the loop last took them, oldest first.
  std::deque<InputEvent>& events();
  glm::ivec2 framebuffer_size() const;
  // Window coordinates to framebuffer pixels (they differ where the framebuffer is scaled).
  glm::vec2 to_pixels(glm::vec2 p) const;
  bool should_close() const;

 private:
  std::unique_ptr<WindowInput> input_;
  GLFWwindow* window_ = nullptr;
  bool imgui_ = false;
};

}  // namespace splitray
