// A projection wall of three screens in stereo, started by the launcher as an operator
// would: one state owner, two precompute nodes (one serving two screens' four views, the
// other the third screen's two) and six view nodes. Every frame a view calls exact must
// be the full trace of its state version seen through its own off-axis frustum, and all
// views must have rendered one state per version (no tearing between walls).
#include <chrono>
#include <csignal>
#include <memory>
#include <thread>
#include <filesystem>
#include <map>
#include <set>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/image.h"
#include "core/scene.h"
#include "core/scene_builders.h"
#include "interact_node/script.h"
#include "interact_node/session.h"
#include "protocol/messages.h"
#include "protocol/zmq_link.h"
#include "tests/test_util.h"
#include "core/tracer.h"
#include "interact_node/wall.h"

namespace splitray {
namespace {

using test::kLaunch;
using test::kTolerance;  // as the split path's own exactness tests

const char* kWall = R"({"size": [96, 64], "stereo": {"eye_separation": 0.065},
  "head": {"position": [0.3, 1.5, 4.5], "right": [1, 0, 0]},
  "screens": [
    {"name": "front", "lower_left": [-3, -0.2, 1.5], "lower_right": [3, -0.2, 1.5], "upper_left": [-3, 3.2, 1.5]},
    {"name": "left", "lower_left": [-3, -0.2, 7.5], "lower_right": [-3, -0.2, 1.5], "upper_left": [-3, 3.2, 7.5]},
    {"name": "floor", "lower_left": [-3, -0.2, 7.5], "lower_right": [3, -0.2, 7.5], "upper_left": [-3, -0.2, 1.5]}]})";

// Head moves (new frusta: new precomputes) and moves of the door (O only).
const char* kWallScript = R"({"frames": [
  {"select": ["door"], "head": {"position": [0.4, 1.5, 4.4]}},
  {"rotate": {"object": "door", "axis": [0, 1, 0], "deg": 25, "pivot": [0.7, 0.4, 0.9]}},
  {"head": {"position": [0.7, 1.6, 4.1], "right": [0.98, 0, 0.2]}},
  {"translate": {"object": "door", "by": [0.1, 0, 0.25]}},
  {"head": {"position": [0.2, 1.4, 4.6], "right": [1, 0, -0.1]}}]})";

// --wait-subscribers counts the views present, not the joins: one that joins and leaves
// twice does not start a wall of two.
TEST(Wall, WaitSubscribersCountsThoseThereNotThoseThatCame) {
  test::TempDir tmp;
  const std::string bus = "ipc://" + tmp.file("bus");
  test::Background owner({SPLITRAY_INTERACT_NODE, "--wall", test::kCave3Wall, "--publish", bus, "--size", "16x16",
                          "--wait-subscribers", "2"});
  auto said = [&](const std::string& what) { return owner.err().find(what) != std::string::npos; };
  for (int i = 0; i < 3000 && !said("waiting for 2 views") && owner.running(); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  ASSERT_TRUE(said("waiting for 2 views")) << owner.err();
  const std::string started = "state owner at version";
  for (int round = 0; round < 2; ++round) {
    auto sub = std::make_unique<protocol::SubscribeLink>(bus);
    (void)sub->receive(std::chrono::milliseconds(300));  // joined: the owner's hellos reach it
    sub.reset();
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  EXPECT_FALSE(said(started)) << "started with no view present: " << owner.err();
  // Two present: it starts.
  protocol::SubscribeLink one(bus), two(bus);
  for (int i = 0; i < 1000 && !said(started) && owner.running(); ++i) {
    (void)one.receive(std::chrono::milliseconds(0));
    (void)two.receive(std::chrono::milliseconds(0));
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_TRUE(said(started)) << owner.err();
  owner.signal(SIGTERM);
  EXPECT_EQ(owner.wait(30.0), 0) << owner.err();
}

// The swap barrier takes Ready only from views, for versions published, with a clock near
// the owner's: a stranger's Ready(view, 2^64 - 1) made every later version swap at once,
// a spoofed shown time made skews of centuries.
TEST(Wall, TheBarrierRefusesWhatNoViewWouldSay) {
  test::TempDir tmp;
  const std::string bus = "ipc://" + tmp.file("bus"), barrier = "ipc://" + tmp.file("barrier");
  test::Background owner({SPLITRAY_INTERACT_NODE, "--wall", test::kCave3Wall, "--publish", bus, "--barrier", barrier,
                          "--size", "16x16", "--out", tmp.file("owner")});
  for (int i = 0; i < 3000 && owner.err().find("state owner at version") == std::string::npos && owner.running(); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  ASSERT_NE(owner.err().find("state owner at version 1"), std::string::npos) << owner.err();
  const std::uint64_t hash = protocol::scene_hash(demo_scene());
  protocol::DealerLink peer(barrier);
  auto send = [&](const auto& message) {
    bool sent = false;  // the link connects in its time: until then a send is refused
    for (int i = 0; i < 500 && !(sent = peer.send(protocol::encode(message))); ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    ASSERT_TRUE(sent);
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  };
  send(protocol::Hello{protocol::kVersion, protocol::Role::Precompute, hash, "not a view"});
  send(protocol::ReadyMsg{0, 1, 0, 0});  // after a hello that did not count
  send(protocol::Hello{protocol::kVersion, protocol::Role::Interact, hash, "a view"});
  send(protocol::ReadyMsg{0, ~std::uint64_t{0}, 0, 0});
  send(protocol::ReadyMsg{0, 1, 1, 1});  // shown at 1 ns after 1970
  send(protocol::ReadyMsg{0, 1, 0, 0});  // what a view says: taken
  owner.signal(SIGTERM);
  ASSERT_EQ(owner.wait(30.0), 0) << owner.err();
  const std::string log = owner.err();
  for (const char* why : {"a hello from a node that is not a view", "a Ready before the view's hello",
                          "a Ready for a version not published yet", "over a minute from this host's clock"})
    EXPECT_NE(log.find(why), std::string::npos) << why << ": " << log;
  const nlohmann::json b = nlohmann::json::parse(test::read_text(tmp.file("owner") + "/stats.json"))["swap_barrier"];
  EXPECT_EQ(b["dropped"], 4) << b.dump();
  for (const auto& v : b["versions"]) EXPECT_TRUE(v["shown_ns"].empty()) << b.dump();
}

TEST(Wall, ThreeScreensInStereoAreEachExactAndNeverTorn) {
  test::TempDir tmp;
  test::write_text(tmp.file("wall.json"), kWall);
  test::write_text(tmp.file("script.json"), kWallScript);
  const auto endpoint = [](int port) { return "tcp://127.0.0.1:" + std::to_string(port); };
  const std::string bus = endpoint(test::free_port()), a = endpoint(test::free_port()), b = endpoint(test::free_port());
  const nlohmann::json cfg = {
      {"mode", "wall"},
      {"scene", "demo"},
      {"bin", SPLITRAY_BINARY_DIR},
      {"wall", tmp.file("wall.json")},
      {"owner", {{"publish", bus}, {"script", tmp.file("script.json")}, {"min_frame_ms", 400}}},
      {"precompute",
       {{{"listen", a}, {"views", {"front.left", "front.right", "left.left", "left.right"}}, {"threads", 1}},
        {{"listen", b}, {"views", {"floor.left", "floor.right"}}, {"threads", 1}}}},
      {"views", {{"out", tmp.file("out")}, {"threads", 1}}}};
  test::write_text(tmp.file("cfg.json"), cfg.dump(2));
  const WallConfig wall = load_wall(tmp.file("wall.json"));
  const std::vector<WallView> views = wall_views(wall);
  ASSERT_EQ(views.size(), 6u);

  // The last version: one for the wall file's state, one after each script frame.
  const std::uint64_t last = 6;
  const auto r = test::run_process(
      {"/usr/bin/python3", kLaunch, tmp.file("cfg.json"), "--", "--until-version", std::to_string(last)}, {}, 240.0);
  ASSERT_EQ(r.exit_code, 0) << r.err;

  // The reference: the script replayed here, each version's state fully traced per view.
  Scene scene(demo_scene());
  const std::vector<ScriptFrame> script = load_script(tmp.file("script.json"), scene.desc(), scene.camera());
  Session replay(scene, wall.width, wall.height, 1, RenderMode::Full);
  const Tracer tracer(scene, 3);  // interact_node's default depth
  std::map<std::uint64_t, std::set<std::uint64_t>> hashes;  // version -> the states views rendered for it
  std::map<std::string, nlohmann::json> stats;
  for (const WallView& v : views) {
    stats[v.name] = nlohmann::json::parse(test::read_text(tmp.file("out") + "/" + v.name + "/stats.json"));
    const auto& written = stats[v.name]["versions"];
    ASSERT_FALSE(written.empty()) << v.name;
    // Each view ends on the last version, from its precompute node's G-buffer.
    EXPECT_EQ(written.back()["version"], last) << v.name;
    EXPECT_EQ(written.back()["mode"], "split") << v.name;
    EXPECT_EQ(written.back()["source"], "tcp") << v.name;
    for (const auto& w : written) hashes[w["version"].get<std::uint64_t>()].insert(w["state_hash"].get<std::uint64_t>());
  }
  for (const auto& [version, states] : hashes) EXPECT_EQ(states.size(), 1u) << "views tore at version " << version;

  int checked = 0, split = 0;
  HeadPose head = wall.head;
  for (std::uint64_t version = 1; version <= last; ++version) {
    if (version > 1) {
      const ScriptFrame& f = script[version - 2];
      if (f.head) head = *f.head;
      replay.apply(f);
    }
    for (const WallView& v : views)
      for (const auto& w : stats[v.name]["versions"]) {
        if (w["version"] != version || w["mode"] == "warped") continue;
        char name[32];
        std::snprintf(name, sizeof name, "frame_v%04llu.exr", static_cast<unsigned long long>(version));
        const Image got = read_exr(tmp.file("out") + "/" + v.name + "/" + name);
        // The frustum from first principles: the eye half the separation along the head's
        // right, the screen's corners as the wall file gives them.
        Camera eye{.eye = head.position + (v.name.ends_with(".left") ? -0.0325f : 0.0325f) * head.right,
                   .screen = wall.screens[static_cast<std::size_t>(v.screen)].screen};
        const Image want = tracer.render(eye, wall.width, wall.height);
        EXPECT_LE(max_abs_diff(got, want), kTolerance) << v.name << " at version " << version << " (" << w["mode"] << ")";
        ++checked;
        split += w["mode"] == "split";
        if (v.name == "front.left" && version == last) {
          // Not an empty picture: the car fills much of the front screen.
          double sum = 0.0;
          for (const glm::vec3& p : got.pixels()) sum += p.x + p.y + p.z;
          EXPECT_GT(sum / got.pixels().size(), 0.05);
        }
      }
  }
  // Every view's last version is split (checked above); how many earlier ones are depends
  // on how fast the precompute nodes keep up (under a sanitizer, views trace most fully).
  EXPECT_GE(checked, 6 * 2);
  EXPECT_GE(split, 6);
  std::cout << "wall: " << checked << " frames checked (" << split << " split) over " << views.size() << " views\n";
}

TEST(Wall, BadWallFilesAreOneLine) {
  test::TempDir tmp;
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"{", "not valid JSON"},
      {R"({"screens": []})", "at least one screen"},
      {R"({"screens": [{"name": "a", "lower_left": [0,0,0], "lower_right": [1,0,0], "upper_left": [0.5,1,0]}]})",
       "not a rectangle"},
      {R"({"screens": [{"lower_left": [0,0,0], "lower_right": [1,0,0], "upper_left": [0,1,0]}]})", "needs a 'name'"},
      {R"({"screens": [{"name": "a", "lower_left": [0,0,0], "lower_right": [1,0,0], "upper_left": [0,1,0]}],
          "stereo": {"eye_separation": -1}})", "eye_separation"},
      {R"({"size": [0, 5], "screens": []})", "'size'"},
      {R"({"screens": [{"name": "a", "lower_left": [0,0,0], "lower_right": [1,0,0], "upper_left": [0,1,0]}],
          "colour": 1})", "unknown key 'colour'"},
  };
  for (const auto& [text, why] : cases) {
    test::write_text(tmp.file("w.json"), text);
    try {
      load_wall(tmp.file("w.json"));
      ADD_FAILURE() << "accepted: " << text;
    } catch (const Error& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(why), std::string::npos) << what;
      EXPECT_NE(what.find("w.json"), std::string::npos) << what;
      EXPECT_EQ(what.find('\n'), std::string::npos) << what;
    }
  }
  // The node says the same, and names the views when one is unknown.
  test::write_text(tmp.file("w.json"), kWall);
  const auto r = test::run_process({SPLITRAY_INTERACT_NODE, "--headless", "--wall", tmp.file("w.json"), "--subscribe",
                                    "tcp://127.0.0.1:1", "--view", "ceiling", "--out", tmp.file("o")});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("no wall view 'ceiling' (the wall has: front.left, front.right"), std::string::npos) << r.err;
}

TEST(Wall, ShippedWallFileLoads) {
  const WallConfig wall = load_wall(std::string(SPLITRAY_SOURCE_DIR) + "/deploy/configs/cave3.wall.json");
  EXPECT_EQ(wall_views(wall).size(), 6u);
}

TEST(Wall, ViewsAreNamedAndPlacedPerEye) {
  const WallConfig wall = parse_wall(kWall, "wall");
  const std::vector<WallView> views = wall_views(wall);
  ASSERT_EQ(views.size(), 6u);
  EXPECT_EQ(views[0].name, "front.left");
  EXPECT_EQ(views[5].name, "floor.right");
  const HeadPose head{{0, 1.5f, 4}, {1, 0, 0}};
  const Camera l = view_camera(wall, views[0], head), rr = view_camera(wall, views[1], head);
  EXPECT_NEAR(rr.eye.x - l.eye.x, 0.065f, 1e-6f);
  EXPECT_EQ(l.screen, wall.screens[0].screen);
  const WallConfig mono = parse_wall(R"({"screens": [{"name": "a", "lower_left": [0,0,0], "lower_right": [1,0,0],
                                          "upper_left": [0,1,0]}], "head": {"position": [0.5, 0.5, 2]}})",
                                     "mono");
  ASSERT_EQ(wall_views(mono).size(), 1u);
  EXPECT_EQ(view_camera(mono, wall_views(mono)[0], mono.head).eye, glm::vec3(0.5f, 0.5f, 2));
}

}  // namespace
}  // namespace splitray
