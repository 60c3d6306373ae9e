#include "interact_node/setup.h"

#include <filesystem>
#include <system_error>

#include "core/atomic_file.h"
#include "core/error.h"

namespace splitray {

std::unique_ptr<Session> make_session(const InteractOptions& o, Scene& scene, int width, int height,
                                      RemoteSource* remote) {
  auto s = std::make_unique<Session>(scene, width, height, o.depth, o.full_mode ? RenderMode::Full : RenderMode::Split,
                                     remote);
  s->set_frames_per_precompute(o.frames_per_precompute);
  s->set_warp_budget(o.warp_budget);
  s->set_max_spp(o.max_spp);
  s->set_exposure(o.exposure);
  s->set_frame_budget(target_hz(o) > 0.0 ? 1000.0 / target_hz(o) : 0.0);
  s->set_predict(o.predict);
  return s;
}

RemoteConfig remote_config(const InteractOptions& o) {
  return RemoteConfig{o.connect, o.shm, o.curve_keys, o.curve_server, o.hints};
}

void make_output_folder(const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (!std::filesystem::is_directory(dir)) throw Error(dir + ": cannot create the output folder");
}

void KeptFiles::written(std::string path) {
  paths_.push_back(std::move(path));
  if (keep_ == 0) {
    paths_.clear();  // all kept: none need be remembered
    return;
  }
  while (paths_.size() > keep_) {
    std::error_code ec;
    std::filesystem::remove(paths_.front(), ec);
    paths_.pop_front();
  }
}

nlohmann::json link_report(const RemoteSource& remote) {
  const RemoteCounters& c = remote.counters();
  nlohmann::json link{{"received", c.received},       {"dropped_invalid", c.dropped_invalid},
                      {"frames", c.frames},           {"frames_stale", c.frames_stale},
                      {"states_sent", c.states_sent},  {"passes", c.passes},
                      {"passes_stale", c.passes_stale}, {"hints_sent", c.hints_sent},
                      {"candidates", c.candidates},   {"candidates_stale", c.candidates_stale},
                      {"candidates_used", c.candidates_used}};
  // A view in row bands: its frames are the bands' together; assembled, the view's
  // G-buffers, and the latest assembly's time.
  if (remote.bands() > 0) {
    link["bands"] = remote.bands();
    link["assembled"] = c.assembled;
    link["assemble_ms"] = c.assemble_ms;
  }
  if (const auto& p = remote.peer_stats())
    link["precompute_node"] = {{"received", p->received},         {"dropped_invalid", p->dropped_invalid},
                               {"frames_sent", p->frames_sent},   {"frames_skipped", p->frames_skipped},
                               {"bytes_sent", p->bytes_sent},     {"precomputes", p->precomputes},
                               {"last_compute_ms", p->last_compute_ms}};
  return link;
}

void write_stats(const std::string& dir, const nlohmann::json& report) {
  write_file_atomically((std::filesystem::path(dir) / "stats.json").string(), report.dump(2) + '\n');
}

}  // namespace splitray
