#include "interact_node/setup.h"

#include <filesystem>
#include <system_error>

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

}  // namespace splitray
