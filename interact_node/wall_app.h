// A projection wall's two roles of interact_node: the state owner, which plays the
// tracked head and the manipulation and publishes one state with every view's camera,
// and a view, which renders its own view of each state it receives (docs/walls.md).
#pragma once

#include <iosfwd>

#include "interact_node/options.h"
#include "core/scene.h"

namespace splitray {

// Both run until SIGINT or SIGTERM (a view also until --until-version); they return the
// process exit code and throw splitray::Error on what they cannot start with.
int run_wall_owner(const InteractOptions& options, Scene& scene, std::ostream& log);
int run_wall_view(const InteractOptions& options, Scene& scene, std::ostream& log);
// A view in a window (wall_window.cpp): full screen on its monitor, or a window of --size.
int run_wall_window(const InteractOptions& options, Scene& scene, std::ostream& log);

}  // namespace splitray
