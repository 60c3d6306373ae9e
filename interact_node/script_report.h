// stats.json of a scripted run, written as the frames go: each frame's entry is written
// when the frame is done and then forgotten, so memory stays flat in the number of frames.
// The document grows under a temporary name (atomic_file.h) and appears as stats.json,
// whole and valid JSON, only at finish(): a run that stops early (a signal) finishes it
// with what was done; one that fails leaves none rather than half of one.
#pragma once

#include <map>
#include <string>

#include <nlohmann/json.hpp>

#include "core/atomic_file.h"
#include "core/tracer.h"

namespace splitray {

class ScriptReport {
 public:
  // `head`: the members before "frames" (scene, size, ...). Throws Error.
  ScriptReport(const std::string& path, const nlohmann::json& head);
  void add_frame(const nlohmann::json& frame);
  std::size_t frames() const { return frames_; }
  // The frames by their "mode", for a run's last line: "split 100, warp 20".
  std::string modes() const;
  // The members after "frames" (the link's counters, ...), then the rename into place.
  void finish(const nlohmann::json& tail);

 private:
  AtomicFile file_;
  std::size_t frames_ = 0;
  std::map<std::string, std::size_t> modes_;
};

// Rays by kind, as every stats.json names them.
nlohmann::json rays_json(const RayCounts& c);

}  // namespace splitray
