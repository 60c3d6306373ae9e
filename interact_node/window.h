// interact_node's window: the headless loop (Session::render, every state change through
// the Session) plus input (GLFW's events into Controls) and display (display.h: an
// OpenGL texture, the selection's highlight and a text overlay on top).
#pragma once

#include <iosfwd>

#include "interact_node/options.h"
#include "core/scene.h"

namespace splitray {

class RemoteSource;

// Opens a window on the display and runs until Esc, the window is closed, or
// --auto-exit-after-frames; returns the exit code. Throws splitray::Error if no window
// can be opened.
int run_window(const InteractOptions& options, Scene& scene, RemoteSource* remote, std::ostream& out);

}  // namespace splitray
