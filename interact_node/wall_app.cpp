#include "interact_node/wall_app.h"

#include <chrono>
#include <cstdio>
#include <map>
#include <memory>
#include <optional>
#include <ostream>
#include <set>
#include <thread>

#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/image.h"
#include "protocol/messages.h"
#include "core/precompute.h"
#include "interact_node/remote.h"
#include "interact_node/script.h"
#include "interact_node/session.h"
#include "interact_node/setup.h"
#include "interact_node/stop_signal.h"
#include "interact_node/swap_barrier.h"
#include "interact_node/tracker.h"
#include "interact_node/wall.h"
#include "interact_node/wall_view.h"
#include "protocol/peer.h"
#include "protocol/zmq_link.h"

namespace splitray {

namespace {

using Clock = std::chrono::steady_clock;

}  // namespace

int run_wall_owner(const InteractOptions& o, Scene& scene, std::ostream& log) {
  const WallConfig wall = load_wall(o.wall);
  const std::vector<WallView> views = wall_views(wall);
  const std::vector<ScriptFrame> script =
      o.script.empty() ? std::vector<ScriptFrame>{} : load_script(o.script, scene.desc(), scene.camera());
  for (std::size_t i = 0; i < script.size(); ++i) {
    if (script[i].camera)
      throw Error(o.script + ": frame " + std::to_string(i) +
                  ": a wall's views follow the 'head', not a 'camera' (see docs/walls.md)");
    // A bad head would give every view a camera it cannot render: refused before anything runs.
    if (script[i].head)
      if (const std::string p = head_problem(wall, *script[i].head); !p.empty())
        throw Error(o.script + ": frame " + std::to_string(i) + ": the head " + p);
  }
  std::unique_ptr<TrackerListener> tracker;
  if (!o.tracker.empty()) {
    tracker = std::make_unique<TrackerListener>(o.tracker, o.tracker_body, wall.tracker_to_room, wall, log,
                                               o.allow_remote);
    log << "interact_node: tracking body " << o.tracker_body << " on udp port " << tracker->port() << std::endl;
  }
  std::uint64_t tracked = 0;  // the serial of the tracker's pose in use
  // With --curve-keys the bus authenticates and encrypts: views need the owner's public key.
  std::optional<protocol::CurveServer> curve;
  if (!o.curve_keys.empty()) curve = protocol::load_curve_server(o.curve_keys, o.curve_allow);
  protocol::PublishLink bus(o.publish, o.allow_remote, curve ? &*curve : nullptr,
                            [&](const std::string& why) { log << "interact_node: " << why << std::endl; });
  // With --barrier, every view shows each version when all are ready for it (or a deadline passed).
  std::optional<SwapBarrier> barrier;
  if (!o.barrier.empty())
    barrier.emplace(o.barrier, o.allow_remote, curve ? &*curve : nullptr, protocol::limits_for(scene.desc()), views,
                    std::chrono::milliseconds(o.swap_timeout_ms), log);
  auto swap = [&] {
    if (barrier)
      if (const auto v = barrier->poll()) bus.publish(protocol::encode(protocol::SwapMsg{*v}));
  };
  // The script's selections and moves are a Session's, as on any interact node; it never renders.
  Session session(scene, wall.width, wall.height, o.depth, RenderMode::Full);
  HeadPose head = wall.head;
  const auto hello = protocol::encode(
      protocol::Hello{protocol::kVersion, protocol::Role::StateOwner, protocol::scene_hash(scene.desc()), "state owner"});
  protocol::ViewStateMsg state;
  std::vector<std::uint8_t> state_bytes;
  auto make_state = [&] {
    state.version += 1;
    state.views.clear();
    for (const WallView& v : views)
      state.views.push_back({v.id, view_camera(wall, v, head), wall.width, wall.height});
    state.selection = normalise_selection(scene, session.selection());
    state.transforms.clear();
    for (ObjectId id = 0; id < scene.object_count(); ++id) state.transforms.push_back(scene.transform(id));
    state.depth = o.depth;
    state_bytes = protocol::encode(state);
    if (barrier) barrier->published(state.version);
  };
  protocol::Every hello_repeat(protocol::kHelloRepeat);
  auto repeat = [&] {
    // A new tracked pose is a new state at once.
    if (tracker)
      if (const auto pose = tracker->latest(); pose && pose->first != tracked && !state_bytes.empty()) {
        tracked = pose->first;
        head = pose->second;
        make_state();
        bus.publish(state_bytes);
      }
    if (!hello_repeat.due(Clock::now())) return;
    bus.publish(hello);
    if (!state_bytes.empty()) bus.publish(state_bytes);
  };

  stop_on_signals();
  log << "interact_node: state owner of " << views.size() << " views on " << bus.endpoint() << std::endl;
  if (o.wait_subscribers > 0) {
    log << "interact_node: waiting for " << o.wait_subscribers << " views to subscribe" << std::endl;
    // Hellos meanwhile: a view that hears none says the owner is missing.
    while (!stop_requested() && bus.subscriptions() < o.wait_subscribers) {
      repeat();
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  }
  const auto pace = std::chrono::milliseconds(std::max(o.min_frame_ms, 1));
  bus.publish(hello);
  // Version 1 is the wall file's head and the scene as loaded; version i + 2 the state
  // after script frame i. Each is shown for `pace` at least.
  for (std::size_t i = 0; i <= script.size() && !stop_requested(); ++i) {
    const auto start = Clock::now();
    if (i > 0 && script[i - 1].head) head = *script[i - 1].head;  // a script's head, until the tracker moves it
    if (i > 0) session.apply(script[i - 1]);
    make_state();
    bus.publish(state_bytes);
    while (!stop_requested() && Clock::now() - start < pace) {
      repeat();
      swap();
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  }
  log << "interact_node: state owner at version " << state.version << "; holding it until stopped" << std::endl;
  while (!stop_requested()) {
    repeat();
    swap();
    std::this_thread::sleep_for(std::chrono::milliseconds(barrier ? 1 : 10));
  }
  if (!o.out.empty()) {
    make_output_folder(o.out);
    nlohmann::json report{{"versions_published", state.version}};
    if (barrier) report["swap_barrier"] = barrier->report();
    write_stats(o.out, report);
  }
  return 0;
}

int run_wall_view(const InteractOptions& o, Scene& scene, std::ostream& log) {
  WallViewNode node(o, scene, log);
  stop_on_signals();
  try {
    // Headless, showing a frame is only the moment it is recorded.
    while (!stop_requested() && !node.step(std::chrono::milliseconds(5), [](std::uint64_t) {})) {
    }
  } catch (const Error&) {
    node.finish();  // what was done, before the one line that says why it stopped
    throw;
  }
  node.finish();
  return 0;
}

}  // namespace splitray
