// interact_node: traces the manipulated objects, composites, shows or writes the image.
#include <iostream>

#include "interact_node/controls.h"
#include "core/error.h"
#include "interact_node/interact_app.h"
#include "interact_node/options.h"

int main(int argc, char** argv) {
  try {
    const splitray::InteractOptions options = splitray::parse_interact_options(argc, argv, std::cout, splitray::window_controls_help());
    if (options.help) return 0;
    return splitray::run_interact(options, std::cout);
  } catch (const std::exception& e) {
    std::cerr << "interact_node: " << e.what() << '\n';
    return 1;
  }
}
