#include "precompute_node/options.h"

#include <map>
#include <ostream>

#include "cli/cli.h"
#include "core/error.h"
#include "protocol/shm_ring.h"
#include "protocol/zmq_link.h"

namespace splitray {

PrecomputeOptions parse_precompute_options(int argc, const char* const* argv, std::ostream& help_out) {
  PrecomputeOptions o;
  CLI::App app{"Precomputes the G-buffers of the scene without the objects being manipulated, for the view state "
               "that interact nodes send, and streams them back. Stops on SIGINT or SIGTERM.",
               "precompute_node"};
  cli::configure(app);
  app.add_option("--scene", o.scene,
                 "the same scene as the interact node's (a file, or a built-in scene), with the same --lights, --up and --ground")
      ->type_name("PATH|demo");
  cli::add_look(app, o.look);
  app.add_option("--listen", o.listen,
                 "tcp://HOST:PORT or ipc://PATH; PORT 0 or * takes a free port, which the log names; an ipc PATH must "
                 "be free or a socket nobody listens on")
      ->type_name("ENDPOINT");
  app.add_flag("--allow-remote", o.allow_remote, "allow a tcp address other than loopback");
  app.add_option("--shm", o.shm,
                 "same host: write frames into the shared-memory ring NAME (e.g. /splitray) instead of sending them "
                 "over the link; one precompute node a name (a second is refused)")
      ->type_name("NAME");
  app.add_flag("--shm-checksum", o.shm_checksum,
               "also checksum every frame in the ring (~0.06 ms per MB on each side; the ring's sequence numbers "
               "already catch torn frames)");
  const std::map<std::string, protocol::Compression> compressions = {
      {"lz4", protocol::Compression::Lz4}, {"zstd", protocol::Compression::Zstd}, {"none", protocol::Compression::None}};
  app.add_option_function<std::string>(
         "--compression", [&o, compressions](const std::string& c) { o.compression = compressions.at(c); },
         "for frames sent over the link")
      ->type_name("lz4|zstd|none")
      ->check(CLI::IsMember({"lz4", "zstd", "none"}))
      ->default_str("lz4");
  cli::add_threads(app, o.threads);
  app.add_option("--curve-keys", o.curve_keys,
                 "authenticate and encrypt the link with CURVE, with this node's key pair (made by --make-keys); "
                 "clients need its .pub file")
      ->type_name("FILE");
  cli::add_curve_allow(app, o.curve_allow, "the interact nodes");
  app.add_option("--make-keys", o.make_keys,
                 "write a new CURVE key pair to PATH (secret: keep it; mode 0600) and its public half to PATH.pub, "
                 "and exit; refused where either exists")
      ->type_name("PATH");
  app.add_flag("--scene-hash", o.print_scene,
               "print the scene's protocol hash (hex) and object count, and exit: what a client in another language "
               "sends in its hello");
  if (!cli::parse(app, argc, argv, help_out)) {
    o.help = true;
    return o;
  }
  protocol::check_endpoint(o.listen, o.allow_remote);
  if (!o.shm.empty()) protocol::ShmRing::check_name(o.shm);
  if (!o.curve_allow.empty() && o.curve_keys.empty()) throw Error("--curve-allow needs --curve-keys");
  return o;
}

}  // namespace splitray
