// precompute_node: precomputes R's G-buffers and streams them to interact nodes.
#include <atomic>
#include <csignal>
#include <cstdio>
#include <iostream>

#include "core/error.h"
#include "protocol/messages.h"
#include "core/scene_builders.h"
#include "protocol/zmq_link.h"
#include "precompute_node/service.h"

namespace {
std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop.store(true); }
}  // namespace

int main(int argc, char** argv) {
  try {
    const splitray::PrecomputeOptions options = splitray::parse_precompute_options(argc, argv, std::cout);
    if (options.help) return 0;
    if (!options.make_keys.empty()) {
      splitray::protocol::make_curve_key_files(options.make_keys);
      std::printf("wrote %s (keep it secret) and %s.pub\n", options.make_keys.c_str(), options.make_keys.c_str());
      return 0;
    }
    if (options.print_scene) {
      const splitray::SceneDesc scene = splitray::load_scene(options.scene, options.look);
      std::printf("%016llx %zu\n", static_cast<unsigned long long>(splitray::protocol::scene_hash(scene)),
                  scene.objects.size());
      return 0;
    }
    std::signal(SIGINT, on_signal);
    std::signal(SIGTERM, on_signal);
    splitray::run_precompute(options, g_stop, std::cerr);
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "precompute_node: " << splitray::one_line(e.what()) << '\n';
    return 1;
  }
}
