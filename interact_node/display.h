// interact_node's display: the frame as the window shows it (an sRGB texture, the
// selection's highlight on top, one texel per pixel), the text overlay, and the back
// buffer read back. Needs the window's current OpenGL context; knows nothing of input.
#pragma once

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdint>
#include <deque>
#include <string>
#include <vector>

#include <glm/glm.hpp>

#include "core/camera.h"
#include "core/image.h"
#include "interact_node/session.h"

namespace splitray {

// The frame as the screen shows it: sRGB texture, the highlight on top (outline and a
// light tint of the selection's pixels, only over their bounding box), both drawn one
// texel per pixel.
class Display {
 public:
  Display();
  ~Display();
  Display(const Display&) = delete;
  Display& operator=(const Display&) = delete;

  void set_image(const Image& image);
  void set_highlight(const std::vector<std::uint8_t>& mask, int width, int height);
  void clear_highlight() { has_highlight_ = false; }
  // Fills `where` (framebuffer pixels from the top left; empty: all of it) with the frame, stretched to it: one
  // texel a pixel where the sizes match (the window; a wall view whose wall file gives the
  // screen's pixels). Draws into the GL draw buffer set (a quad-buffered wall: each eye's).
  void draw(int fb_width, int fb_height, PixelRect where = {}) const;

 private:
  SrgbEncoder encode_;
  std::vector<std::uint8_t> rgba_;
  unsigned int tex_[2] = {0, 0};  // GLuint
  int width_ = 0, height_ = 0;
  glm::ivec2 image_size_{0}, highlight_size_{0};
  std::array<int, 4> box_{};
  bool has_highlight_ = false;
};

// Events a second (frames shown, precomputes), counted over the last second (or since the
// start, if sooner): the overlay's rates.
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

// What the overlay's text says (the window's figures at the time of drawing).
struct OverlayText {
  double interaction_hz = 0.0;
  int width = 0, height = 0;
  FrameStats last;
  int max_spp = 0;
  std::string lighting;
  std::string up_note;  // up_axis_note(): which up axis was taken where the file says none
  int depth = 0;
  bool show_precompute = false;  // the precompute runs in this process
  double precompute_ms = 0.0, precompute_hz = 0.0;
  std::string selection;  // the selected objects' names, "" for none
  std::string link;
  bool show_help = false;
};
// The overlay (ImGui, whose context the window set up) over what is drawn so far.
void draw_overlay(const OverlayText& t);

// The back buffer, rows top to bottom.
Image8 read_back(int width, int height);

}  // namespace splitray
