// precompute_node's command line.
#pragma once

#include <iosfwd>
#include <string>
#include <vector>

#include "protocol/messages.h"
#include "core/scene_look.h"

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

// Throws splitray::Error with a one-line message on a bad command line. With -h or --help,
// writes the help (each option with its default) to `help_out` and sets `help`.
PrecomputeOptions parse_precompute_options(int argc, const char* const* argv, std::ostream& help_out);

}  // namespace splitray
