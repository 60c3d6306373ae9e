#include "interact_node/display.h"

#include <algorithm>
#include <type_traits>

#include <GL/gl.h>
#include <backends/imgui_impl_glfw.h>
#include <backends/imgui_impl_opengl2.h>
#include <imgui.h>
#include <tbb/parallel_for.h>

#include "interact_node/controls.h"

namespace splitray {

static_assert(std::is_same_v<GLuint, unsigned int>, "display.h holds GL textures as unsigned int");

namespace {

void upload(GLuint tex, int w, int h, const void* data, glm::ivec2& size) {
  glBindTexture(GL_TEXTURE_2D, tex);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 4);
  if (size != glm::ivec2(w, h)) {
    glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA8, w, h, 0, GL_RGBA, GL_UNSIGNED_BYTE, data);
    size = {w, h};
  } else {
    glTexSubImage2D(GL_TEXTURE_2D, 0, 0, 0, w, h, GL_RGBA, GL_UNSIGNED_BYTE, data);
  }
}
void quad(GLuint tex, float x0, float y0, float x1, float y1) {
  glBindTexture(GL_TEXTURE_2D, tex);
  glBegin(GL_QUADS);
  glTexCoord2f(0, 0), glVertex2f(x0, y0);
  glTexCoord2f(1, 0), glVertex2f(x1, y0);
  glTexCoord2f(1, 1), glVertex2f(x1, y1);
  glTexCoord2f(0, 1), glVertex2f(x0, y1);
  glEnd();
}

}  // namespace

Display::Display() {
  glGenTextures(2, tex_);
  for (GLuint t : tex_) {
    glBindTexture(GL_TEXTURE_2D, t);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  }
}
Display::~Display() { glDeleteTextures(2, tex_); }

void Display::set_image(const Image& image) {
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

void Display::set_highlight(const std::vector<std::uint8_t>& mask, int width, int height) {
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

void Display::draw(int fb_width, int fb_height, PixelRect where) const {
  if (where.empty()) where = {0, 0, fb_width, fb_height};
  const int w = where.x1 - where.x0, h = where.y1 - where.y0;
  const int gl_y = fb_height - where.y1;  // GL counts rows from the bottom
  glViewport(where.x0, gl_y, w, h);
  glEnable(GL_SCISSOR_TEST);
  glScissor(where.x0, gl_y, w, h);
  glClearColor(0.0f, 0.0f, 0.0f, 1.0f);
  glClear(GL_COLOR_BUFFER_BIT);
  glDisable(GL_SCISSOR_TEST);
  glMatrixMode(GL_PROJECTION);
  glLoadIdentity();
  // The image's pixels, y down as its rows, over the whole rectangle.
  glOrtho(0.0, std::max(width_, 1), std::max(height_, 1), 0.0, -1.0, 1.0);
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
  glViewport(0, 0, fb_width, fb_height);  // the overlay's
}

void draw_overlay(const OverlayText& t) {
  ImGui_ImplOpenGL2_NewFrame();
  ImGui_ImplGlfw_NewFrame();
  ImGui::NewFrame();
  ImGui::SetNextWindowPos(ImVec2(8, 8));
  ImGui::SetNextWindowBgAlpha(0.55f);
  const ImGuiWindowFlags flags = ImGuiWindowFlags_NoDecoration | ImGuiWindowFlags_NoInputs |
                                 ImGuiWindowFlags_AlwaysAutoResize | ImGuiWindowFlags_NoSavedSettings |
                                 ImGuiWindowFlags_NoFocusOnAppearing | ImGuiWindowFlags_NoNav;
  ImGui::Begin("stats", nullptr, flags);
  // At rest the view refines (the line below says how far): a rate there says nothing.
  if (t.last.mode == RenderMode::Refined)
    ImGui::Text("at rest, %d x %d", t.width, t.height);
  else
    ImGui::Text("interaction %.1f Hz, %d x %d", t.interaction_hz, t.width, t.height);
  // The frame's mode and where R came from; a full frame in split mode means R for
  // this state has not arrived yet (or the frame had to be traced here).
  const FrameStats& last = t.last;
  const char* mode = mode_name(last.mode);
  if (last.source == protocol::Transport::Self)
    ImGui::Text("mode %s, R: self", mode);
  else
    ImGui::Text("mode %s, R: %s%s, age %.0f ms", mode, protocol::to_string(last.source),
                last.candidate ? " (candidate)" : "", last.frame_age_ms);
  if (last.mode == RenderMode::Split)
    ImGui::Text("update %.1f ms, O covers %.1f%%", last.update_ms, 100.0 * last.o_coverage);
  else if (last.mode == RenderMode::Full)
    ImGui::Text("full trace %.1f ms", last.full_ms);
  else if (last.mode == RenderMode::Refined)
    ImGui::Text("%s %d/%d spp", last.refined_fully ? "refined" : "refining", last.spp, t.max_spp);
  else
    ImGui::Text("warp %.1f ms", last.warp_ms);
  ImGui::Text("lights: %s, depth %d", t.lighting.c_str(), t.depth);
  if (!t.up_note.empty()) ImGui::Text("%s", t.up_note.c_str());
  if (t.show_precompute) ImGui::Text("precompute %.1f ms, %.1f /s", t.precompute_ms, t.precompute_hz);
  ImGui::Text("selection: %s", t.selection.empty() ? "none" : t.selection.c_str());
  ImGui::Text("link: %s", t.link.c_str());
  ImGui::TextDisabled("h: controls");
  const float below = ImGui::GetWindowPos().y + ImGui::GetWindowSize().y + 8.0f;
  ImGui::End();
  if (t.show_help) {
    ImGui::SetNextWindowPos(ImVec2(8, below), ImGuiCond_Always);
    ImGui::SetNextWindowBgAlpha(0.7f);
    ImGui::Begin("controls", nullptr, flags);
    ImGui::TextUnformatted(window_controls_help());
    ImGui::End();
  }
  ImGui::Render();
  ImGui_ImplOpenGL2_RenderDrawData(ImGui::GetDrawData());
}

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

}  // namespace splitray
