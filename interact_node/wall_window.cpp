// A wall's view in a window: the WallViewNode's frames drawn by the window's Display, one
// eye filling the window, both side by side or top and bottom, or each in its back buffer
// of a quad-buffered visual; full screen on the screen's monitor, or a window of --size.
#include <cstdio>
#include <filesystem>
#include <memory>
#include <ostream>
#include <vector>

#define GLFW_INCLUDE_NONE
#include <GL/gl.h>
#include <GLFW/glfw3.h>

#include "core/error.h"
#include "core/image.h"
#include "interact_node/display.h"
#include "interact_node/gl_window.h"
#include "interact_node/setup.h"
#include "interact_node/stop_signal.h"
#include "interact_node/wall_app.h"
#include "interact_node/wall_view.h"

namespace splitray {

int run_wall_window(const InteractOptions& o, Scene& scene, std::ostream& log) {
  WallViewNode node(o, scene, log);
  const WallOutput& out = node.output();
  WindowSpec spec;
  spec.title = "splitray: " + out.name;
  spec.quad_buffer = out.layout == StereoMode::QuadBuffer;
  if (o.size_given) {
    spec.width = o.width;
    spec.height = o.height;
  } else {
    spec.full_screen = true;
    spec.monitor = o.monitor.empty() ? node.wall().screens.at(static_cast<std::size_t>(out.screen)).monitor : o.monitor;
  }
  GlWindow gl(spec);
  std::vector<std::unique_ptr<Display>> displays;
  for (std::size_t i = 0; i < node.eyes().size(); ++i) displays.push_back(std::make_unique<Display>());
  if (!o.window_dump.empty()) make_output_folder(o.window_dump);
  KeptFiles dumps_kept(static_cast<std::size_t>(o.keep_frames));
  bool overlay = false;  // a wall shows the picture only; h shows the figures
  Rate shown_rate(std::chrono::steady_clock::now());

  auto show = [&](std::uint64_t version) {
    shown_rate.tick(std::chrono::steady_clock::now());
    const glm::ivec2 fb = glm::max(gl.framebuffer_size(), glm::ivec2(1));
    glViewport(0, 0, fb.x, fb.y);
    for (std::size_t i = 0; i < displays.size(); ++i) {
      const WallViewNode::Eye& e = node.eyes()[i];
      displays[i]->set_image(e.session->image());
      const int k = static_cast<int>(i);
      PixelRect where;  // all of it
      if (out.layout == StereoMode::SideBySide) where = {k * fb.x / 2, 0, (k + 1) * fb.x / 2, fb.y};
      if (out.layout == StereoMode::TopBottom) where = {0, k * fb.y / 2, fb.x, (k + 1) * fb.y / 2};
      if (out.layout == StereoMode::QuadBuffer) glDrawBuffer(k == 0 ? GL_BACK_LEFT : GL_BACK_RIGHT);
      displays[i]->draw(fb.x, fb.y, where);
    }
    if (out.layout == StereoMode::QuadBuffer) glDrawBuffer(GL_BACK);
    if (overlay) {
      const WallViewNode::Eye& e = node.eyes().front();
      OverlayText t;
      t.interaction_hz = shown_rate.hz(std::chrono::steady_clock::now());
      t.width = node.wall().width;
      t.height = node.wall().height;
      if (e.last) t.last = *e.last;
      t.lighting = scene.desc().lighting;
      t.up_note = up_axis_note(scene.desc());
      t.depth = o.depth;
      for (ObjectId id : e.session->selection())
        t.selection += (t.selection.empty() ? "" : ", ") + scene.object(id).name;
      t.link = "view " + out.name + ", state " + std::to_string(version) + " from " + o.subscribe +
               (o.connect.empty() ? "" : ", R from " + o.connect);
      draw_overlay(t);
    }
    if (!o.window_dump.empty()) {
      // What the screen gets, read back before the swap: the last frame shown of each version.
      char name[40];
      std::snprintf(name, sizeof name, "shown_v%04llu.png", static_cast<unsigned long long>(version));
      if (out.layout == StereoMode::QuadBuffer) glReadBuffer(GL_BACK_LEFT);
      const std::string path = (std::filesystem::path(o.window_dump) / name).string();
      write_png(path, read_back(fb.x, fb.y));
      dumps_kept.written(path);
    }
    glfwSwapBuffers(gl.glfw());
  };

  stop_on_signals();
  try {
    bool quit = false;
    while (!quit && !stop_requested()) {
      glfwPollEvents();
      if (gl.should_close()) break;
      for (; !gl.events().empty(); gl.events().pop_front()) {
        const InputEvent& e = gl.events().front();
        if (e.kind != InputEvent::Kind::Key) continue;
        if (e.key == kEscape) quit = true;
        if (e.key == 'h') {
          overlay = !overlay;
          if (node.version() != 0) show(node.version());
        }
      }
      if (node.step(std::chrono::milliseconds(2), show)) break;
    }
  } catch (const Error&) {
    node.finish();
    throw;
  }
  node.finish();
  return 0;
}

}  // namespace splitray
