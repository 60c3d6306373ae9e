// What the benchmarks share: timing, medians, and the common command-line options.
#pragma once

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <functional>
#include <iostream>
#include <string>
#include <vector>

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
  bool help = false;
};

// Parses --scene, --size, --depth, --frames and --help; any other option goes to `extra`
// (given the option and a function that takes its value), which returns false if it does
// not know it. Throws splitray::Error.
using Extra = std::function<bool(const std::string&, const std::function<std::string()>&)>;
inline Options parse_options(int argc, char** argv, Options o, const Extra& extra = {}) {
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const std::function<std::string()> next = [&]() -> std::string {
      if (i + 1 >= argc) throw Error(a + " needs a value");
      return argv[++i];
    };
    if (a == "--help" || a == "-h") {
      o.help = true;
    } else if (a == "--scene") {
      o.scene = next();
    } else if (a == "--size") {
      const std::string s = next();
      if (std::sscanf(s.c_str(), "%dx%d", &o.width, &o.height) != 2 || o.width <= 0 || o.height <= 0)
        throw Error("--size expects WxH, got '" + s + "'");
    } else if (a == "--depth") {
      o.depth = std::stoi(next());
    } else if (a == "--frames") {
      o.frames = std::max(1, std::stoi(next()));
    } else if (!extra || !extra(a, next)) {
      throw Error("unknown option '" + a + "' (see --help)");
    }
  }
  return o;
}

}  // namespace splitray::bench
