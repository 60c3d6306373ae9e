#include "interact_node/wall_app.h"

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <ostream>
#include <set>
#include <thread>

#include <nlohmann/json.hpp>

#include "core/atomic_file.h"
#include "core/error.h"
#include "core/image.h"
#include "protocol/messages.h"
#include "core/precompute.h"
#include "interact_node/remote.h"
#include "interact_node/script.h"
#include "interact_node/session.h"
#include "interact_node/setup.h"
#include "interact_node/stop_signal.h"
#include "interact_node/tracker.h"
#include "interact_node/wall.h"
#include "protocol/peer.h"
#include "protocol/zmq_link.h"

namespace splitray {

namespace {

using Clock = std::chrono::steady_clock;

std::string version_name(std::uint64_t v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "frame_v%04llu.exr", static_cast<unsigned long long>(v));
  return buf;
}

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
    tracker = std::make_unique<TrackerListener>(o.tracker, o.tracker_body, wall.tracker_to_room, wall, log);
    log << "interact_node: tracking body " << o.tracker_body << " on udp port " << tracker->port() << std::endl;
  }
  std::uint64_t tracked = 0;  // the serial of the tracker's pose in use
  // With --curve-keys the bus authenticates and encrypts: views need the owner's public key.
  std::optional<protocol::CurveServer> curve;
  if (!o.curve_keys.empty()) curve = protocol::load_curve_server(o.curve_keys);
  protocol::PublishLink bus(o.publish, o.allow_remote, curve ? &*curve : nullptr,
                            [&](const std::string& why) { log << "interact_node: " << why << std::endl; });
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
    while (!stop_requested() && bus.subscriptions() < o.wait_subscribers) std::this_thread::sleep_for(std::chrono::milliseconds(10));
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
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  }
  log << "interact_node: state owner at version " << state.version << "; holding it until stopped" << std::endl;
  while (!stop_requested()) {
    repeat();
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return 0;
}

int run_wall_view(const InteractOptions& o, Scene& scene, std::ostream& log) {
  const WallConfig wall = load_wall(o.wall);
  const std::vector<WallView> views = wall_views(wall);
  const WallView& me = find_view(views, o.view);
  const std::unique_ptr<RemoteSource> remote = connect_remote(remote_config(o), scene, log);
  Session session(scene, wall.width, wall.height, o.depth, o.full_mode ? RenderMode::Full : RenderMode::Split,
                  remote.get());
  session.set_warp_budget(o.warp_budget);
  std::optional<protocol::CurveClient> curve;
  if (!o.curve_bus.empty()) curve = protocol::load_curve_client(o.curve_keys, o.curve_bus);
  protocol::SubscribeLink bus(o.subscribe, curve ? &*curve : nullptr);
  const protocol::Limits limits = protocol::limits_for(scene.desc());
  if (!o.out.empty()) make_output_folder(o.out);

  bool owner_known = false;          // its hello has been accepted
  std::uint64_t version = 0, hash = 0;  // the state in use
  std::set<std::string> logged;
  auto log_once = [&](const std::string& line) {
    if (logged.insert(line).second) log << "interact_node: " << line << std::endl;
  };
  std::uint64_t states = 0, dropped = 0, renders = 0;
  double render_ms = 0.0;  // all renders'
  std::map<std::string, std::uint64_t> modes;  // renders by mode
  // From the first frame made of a precompute node's G-buffer on: the steady rate.
  std::optional<Clock::time_point> served_since;
  std::uint64_t served_renders = 0;
  nlohmann::json written = nlohmann::json::array();
  std::optional<FrameStats> last;  // the newest frame of `version`, not yet written
  std::uint64_t remote_frames = 0;
  const auto t0 = Clock::now();

  auto write_last = [&] {
    if (!last) return;
    written.push_back({{"version", version}, {"mode", mode_name(last->mode)}, {"source", protocol::to_string(last->source)}, {"state_hash", hash}});
    if (!o.out.empty() && !o.stats_only)
      write_exr((std::filesystem::path(o.out) / version_name(version)).string(), session.image(), o.exr_pixel);
    last.reset();
  };
  // A frame from a G-buffer of the current state: what the view shows once all is in.
  auto settled = [&](const FrameStats& s) {
    if (s.mode == RenderMode::Warped) return false;
    if (!remote) return true;
    return s.mode == RenderMode::Split && s.source != protocol::Transport::Self;
  };

  stop_on_signals();
  log << "interact_node: wall view '" << me.name << "' (view " << me.id << ") of the states on " << o.subscribe
      << std::endl;
  while (!stop_requested()) {
    // Every message there is; the newest state wins.
    std::optional<protocol::ViewStateMsg> next;
    std::uint64_t next_hash = 0;
    for (int i = 0; i < 256; ++i) {
      auto r = bus.receive(i == 0 ? std::chrono::milliseconds(5) : std::chrono::milliseconds(0));
      if (!r) break;
      try {
        protocol::Message m = protocol::decode(r->bytes, limits);
        if (auto* h = std::get_if<protocol::Hello>(&m)) {
          if (h->role != protocol::Role::StateOwner) throw Error("a hello from a node that is not a state owner");
          owner_known = true;
        } else if (auto* s = std::get_if<protocol::ViewStateMsg>(&m)) {
          if (!owner_known) continue;  // nothing before the owner's hello
          ++states;
          // Two views rendered the same state iff they got the same bytes from the one owner.
          const std::uint64_t h = protocol::message_hash(r->bytes);
          if (h == (next ? next_hash : hash)) continue;  // the owner repeating itself
          next = std::move(*s);
          next_hash = h;
        }
      } catch (const std::exception& e) {
        ++dropped;
        if (auto* d = dynamic_cast<const protocol::DecodeError*>(&e);
            d && (d->kind() == protocol::DecodeError::Kind::WrongScene ||
                  d->kind() == protocol::DecodeError::Kind::WrongVersion))
          owner_known = false;
        log_once(std::string("dropped a message from the state owner: ") + one_line(e.what()) +
                 " (more are counted, not logged)");
      }
    }
    bool changed = false;
    if (next) {
      const auto it = std::find_if(next->views.begin(), next->views.end(),
                                   [&](const protocol::View& v) { return v.id == me.id; });
      if (it == next->views.end() || it->width != wall.width || it->height != wall.height ||
          next->transforms.size() != scene.object_count()) {
        ++dropped;
        log_once("a state without view " + std::to_string(me.id) + " of " + std::to_string(wall.width) + "x" +
                 std::to_string(wall.height) + ": is the state owner's wall file this one?");
      } else {
        write_last();
        version = next->version;
        hash = next_hash;
        session.set_camera(it->camera);
        session.select(next->selection);
        session.set_transforms(next->transforms);
        changed = true;
      }
    }
    if (remote) remote->poll(std::chrono::milliseconds(0));
    const std::uint64_t arrived = remote ? remote->counters().frames : 0;
    if (version == 0) continue;
    // Render when the state changed, or when a precompute's frame may settle it.
    if (!changed && !(last && !settled(*last) && arrived != remote_frames)) continue;
    remote_frames = arrived;
    const auto r0 = Clock::now();
    last = session.render();
    render_ms += std::chrono::duration<double, std::milli>(Clock::now() - r0).count();
    ++renders;
    ++modes[mode_name(last->mode)];
    if (!served_since && remote && last->mode != RenderMode::Full && last->source != protocol::Transport::Self) served_since = Clock::now();
    if (served_since) ++served_renders;
    if (o.until_version > 0 && version >= static_cast<std::uint64_t>(o.until_version) && settled(*last)) break;
  }
  write_last();
  if (!o.out.empty()) {
    const std::string path = (std::filesystem::path(o.out) / "stats.json").string();
    const double seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    nlohmann::json report{{"view", me.name},       {"view_id", me.id},   {"width", wall.width},
                          {"height", wall.height}, {"states", states},   {"dropped", dropped},
                          {"renders", renders},    {"seconds", seconds}, {"versions", written}};
    report["render_ms_mean"] = renders ? render_ms / static_cast<double>(renders) : 0.0;
    if (served_since)
      report["served"] = {{"renders", served_renders},
                          {"seconds", std::chrono::duration<double>(Clock::now() - *served_since).count()}};
    report["renders_by_mode"] = modes;
    if (remote) {
      report["link"] = {{"frames", remote->counters().frames}, {"frames_stale", remote->counters().frames_stale}};
      if (const auto& p = remote->peer_stats())
        report["link"]["precompute_node"] = {{"precomputes", p->precomputes}, {"frames_sent", p->frames_sent},
                                             {"frames_skipped", p->frames_skipped},
                                             {"last_compute_ms", p->last_compute_ms}};
    }
    write_file_atomically(path, report.dump(2) + '\n');
  }
  return 0;
}

}  // namespace splitray
