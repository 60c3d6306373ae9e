// The precompute service: follows the view state that interact nodes send, precomputes
// R's G-buffers for the newest state at its own (navigation) rate, and streams them:
// over the ZeroMQ link under credit-based flow control, or into a shared-memory ring.
// It never waits for an interact node: a slow one gets fewer, newer frames.
#pragma once

#include <atomic>
#include <cstdint>
#include <iosfwd>
#include <string>
#include <vector>

#include "messages.h"
#include "scene_look.h"

namespace splitray {

struct PrecomputeOptions {
  std::string scene = "demo";
  Look look;  // --lights, --up: as the interact node's
  std::string listen = "tcp://127.0.0.1:5560";
  bool allow_remote = false;
  std::string shm;  // ring name: frames go there instead of over the link
  bool shm_checksum = false;  // checksum every frame in the ring (the seqlock already guards it)
  protocol::Compression compression = protocol::Compression::Lz4;
  int threads = 0;
  bool help = false;
  bool print_scene = false;  // print the scene's hash and object count, and exit
  std::string curve_keys;                 // this node's CURVE key pair: the link authenticates and encrypts
  std::vector<std::string> curve_allow;   // public key files of the interact nodes let in (none: any with our key)
  std::string make_keys;                  // write a new key pair to this path (+ .pub) and exit
};

PrecomputeOptions parse_precompute_options(int argc, const char* const* argv);
const char* precompute_usage();

// Runs until `stop` becomes true. Logs one line per event worth knowing to `log`.
void run_precompute(const PrecomputeOptions& options, const std::atomic<bool>& stop, std::ostream& log);

}  // namespace splitray
