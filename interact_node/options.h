// interact_node's command line.
#pragma once

#include <optional>
#include <string>

#include "image.h"

namespace splitray {

struct InteractOptions {
  std::string scene = "demo";
  bool headless = false;
  bool list_objects = false;
  bool help = false;
  int width = 1280, height = 720;
  int depth = 1;
  int threads = 0;  // 0: all cores
  std::string out;
  std::string export_scene;
  ExrPixel exr_pixel = ExrPixel::Float;
};

// Throws splitray::Error with a one-line message on a bad command line.
InteractOptions parse_interact_options(int argc, const char* const* argv);
const char* interact_usage();

}  // namespace splitray
