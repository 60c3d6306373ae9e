// What interact_node's front ends (the headless run, the window, a wall's view) set up the
// same way from the command line: the Session's settings, the precompute node's link, and
// the folder that outputs go in.
#pragma once

#include <memory>
#include <cstddef>
#include <deque>
#include <string>

#include <nlohmann/json.hpp>

#include "core/scene.h"
#include "interact_node/options.h"
#include "interact_node/remote.h"
#include "interact_node/session.h"

namespace splitray {

// A Session of `width` x `height` pixels set up as the options ask: split or full
// (--mode), --depth, --frames-per-precompute, --warp-budget, --max-spp and --exposure.
std::unique_ptr<Session> make_session(const InteractOptions& options, Scene& scene, int width, int height,
                                      RemoteSource* remote);

// What connect_remote needs of the options: --connect, --shm, --curve-keys, --curve-server
// and --no-hints.
RemoteConfig remote_config(const InteractOptions& options);

// Creates the folder `dir` (with its parents) unless it exists; Error naming it if it
// cannot be made a folder.
void make_output_folder(const std::string& dir);

// Files written one after another of which only the newest `keep` stay (0: all): a wall
// view's frame a state version, which a tracked head makes 60 a second.
class KeptFiles {
 public:
  explicit KeptFiles(std::size_t keep) : keep_(keep) {}
  // `path` was written: the oldest beyond `keep` is removed.
  void written(std::string path);

 private:
  std::size_t keep_;
  std::deque<std::string> paths_;
};

// What crossed a precompute node's link, both ends' counters (the node's as it last sent
// them): the "link" entry of every stats.json.
nlohmann::json link_report(const RemoteSource& remote);
// Writes `report` as DIR/stats.json, whole or not at all.
void write_stats(const std::string& dir, const nlohmann::json& report);

}  // namespace splitray
