// What the benchmarks share: timing, medians, and the common command-line options.
#pragma once

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <string>
#include <vector>

#include "cli/cli.h"
#include "core/error.h"

namespace splitray::bench {

using Clock = std::chrono::steady_clock;

inline double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

inline double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

struct Options {
  std::string scene = "demo";
  int width = 1280, height = 720, depth = 1, frames = 5;
};

// A benchmark's command line: `about` for its help, then --scene, --size, --depth and
// --frames into `o` (their defaults as `o` has them); the benchmark declares its own
// options on the app it gets, then calls parse().
inline void add_common_options(CLI::App& app, Options& o) {
  cli::configure(app);
  app.add_option("--scene", o.scene, "scene file or a built-in scene (demo, stress, mirrors)")->type_name("PATH|NAME");
  cli::add_size(app, o.width, o.height);
  cli::add_depth(app, o.depth);
  app.add_option("--frames", o.frames, "frames timed (the figures are their medians)")->type_name("N")->check(CLI::Range(1, 100000));
}

// False where --help was asked (then printed). Throws splitray::Error on a bad command line.
inline bool parse(CLI::App& app, int argc, char** argv) { return cli::parse(app, argc, argv, std::cout); }

}  // namespace splitray::bench
