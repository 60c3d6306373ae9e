// A wall's views in windows and its swap barrier, with real processes: a state owner and
// view nodes, each window in an X server of its own (Xvfb, one screen the size of its
// monitor: a wall's two screens are two display hosts here, as on a real wall). Every
// window's read-back of each version must be the full trace of that version through each
// eye's frustum, and the barrier records when each view showed it.
#include <csignal>
#include <filesystem>
#include <thread>

#include <set>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/image.h"
#include "core/scene.h"
#include "core/scene_builders.h"
#include "core/tracer.h"
#include "interact_node/script.h"
#include "interact_node/session.h"
#include "interact_node/wall.h"
#include "protocol/zmq_link.h"
#include "tests/test_util.h"

namespace splitray {
namespace {

constexpr int kEyeW = 64, kEyeH = 36;  // each eye

std::string wall_text(const char* front_stereo, const char* left_stereo) {
  return std::string(R"({"size": [64, 36], "stereo": {"eye_separation": 0.065},
  "head": {"position": [0.3, 1.5, 4.5], "right": [1, 0, 0]},
  "screens": [
    {"name": "front", "lower_left": [-3, -0.2, 1.5], "lower_right": [3, -0.2, 1.5], "upper_left": [-3, 3.2, 1.5],
     "monitor": 0, "stereo": ")") + front_stereo + R"("},
    {"name": "left", "lower_left": [-3, -0.2, 7.5], "lower_right": [-3, -0.2, 1.5], "upper_left": [-3, 3.2, 7.5],
     "stereo": ")" + left_stereo + R"("}]})";
}

// Head moves (new frusta) and a move of the door.
const char* kWallWindowScript = R"({"frames": [
  {"select": ["door"], "head": {"position": [0.4, 1.5, 4.4]}},
  {"rotate": {"object": "door", "axis": [0, 1, 0], "deg": 25, "pivot": [0.7, 0.4, 0.9]}},
  {"head": {"position": [0.7, 1.6, 4.1], "right": [0.98, 0, 0.2]}}]})";
constexpr std::uint64_t kLast = 4;  // the wall file's state, then one a script frame
// How long the owner shows each version where every view must show every one: a view
// under a sanitizer may take longer than 500 ms to open its window and render its first
// frame, and a view that is late takes the newest version, skipping the one before.
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
constexpr int kEveryVersionPaceMs = 2000;
#else
constexpr int kEveryVersionPaceMs = 500;
#endif

std::string endpoint(int port) { return "tcp://127.0.0.1:" + std::to_string(port); }

bool wait_for(const std::function<bool()>& done, double seconds = 60.0) {
  for (int i = 0; i < seconds * 100; ++i) {
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return done();
}

// A view node in a window, in an X server of its own whose one screen is `screen` pixels.
std::vector<std::string> windowed(const std::string& screen, std::vector<std::string> args) {
  // The GL driver's allocations are not this code's (as in the window tests).
  std::vector<std::string> argv = {test::xvfb_run(),
                                   "-a",
                                   "-s",
                                   "-screen 0 " + screen + "x24",
                                   "/usr/bin/env",
                                   "LSAN_OPTIONS=detect_leaks=0",
                                   SPLITRAY_INTERACT_NODE};
  argv.insert(argv.end(), args.begin(), args.end());
  return argv;
}

// A wall of two screens in stereo (each as given) with the script above, and its state owner's command
// line: a state bus and a barrier, waiting for two views, the barrier's stats in owner/.
struct OwnedWall {
  test::TempDir tmp;
  std::string bus = endpoint(test::free_port()), barrier = endpoint(test::free_port());
  explicit OwnedWall(const char* front_stereo, const char* left_stereo = nullptr) {
    test::write_text(tmp.file("wall.json"), wall_text(front_stereo, left_stereo ? left_stereo : front_stereo));
    test::write_text(tmp.file("script.json"), kWallWindowScript);
  }
  std::vector<std::string> owner(int min_frame_ms, std::vector<std::string> extra = {}) const {
    std::vector<std::string> argv = {SPLITRAY_INTERACT_NODE, "--wall", tmp.file("wall.json"), "--publish", bus,
                                     "--barrier", barrier, "--script", tmp.file("script.json"), "--min-frame-ms",
                                     std::to_string(min_frame_ms), "--wait-subscribers", "2", "--out",
                                     tmp.file("owner")};
    argv.insert(argv.end(), extra.begin(), extra.end());
    return argv;
  }
};

// The largest difference between `b` and the part of `a` whose top left is (x0, y0).
int max_diff(const Image8& a, int x0, int y0, const Image8& b) {
  int d = 0;
  for (int y = 0; y < b.height; ++y)
    for (int x = 0; x < b.width; ++x)
      for (int c = 0; c < 3; ++c)
        d = std::max(d, std::abs(int(a.rgb[(static_cast<std::size_t>(y0 + y) * a.width + x0 + x) * 3 + c]) -
                                 int(b.rgb[(static_cast<std::size_t>(y) * b.width + x) * 3 + c])));
  return d;
}

// The front screen shows its eyes side by side (a monitor of 128x36), the left screen top
// and bottom (64x72).
TEST(WallWindow, TwoScreensInStereoShowEveryVersionExactlyAndTogether) {
  if (test::xvfb_run().empty()) GTEST_SKIP() << "no xvfb-run";
  const OwnedWall w("side-by-side", "top-bottom");
  const test::TempDir& tmp = w.tmp;
  const std::string &bus = w.bus, &barrier = w.barrier;
  test::Background owner(w.owner(kEveryVersionPaceMs));
  // Full screen (no --size) on each X server's one monitor: both eyes of a screen.
  std::vector<std::unique_ptr<test::Background>> views;
  for (const char* name : {"front", "left"}) {
    const std::string out = tmp.file(name);
    views.push_back(std::make_unique<test::Background>(
        windowed(name == std::string("front") ? "128x36" : "64x72", {"--wall", tmp.file("wall.json"), "--subscribe", bus, "--barrier", barrier, "--view",
                            name, "--out", out, "--window-dump", out + "/shown", "--until-version",
                            std::to_string(kLast), "--threads", "1"})));
    // xvfb-run -a takes the first free display: one at a time, so two do not take the same.
    ASSERT_TRUE(wait_for([&] { return views.back()->err().find("wall view") != std::string::npos ||
                                      !views.back()->running(); }))
        << views.back()->err();
  }
  for (auto& v : views) ASSERT_EQ(v->wait(120.0), 0) << v->err() << v->out();
  owner.signal(SIGTERM);
  ASSERT_EQ(owner.wait(30.0), 0) << owner.err();

  // The reference: the script replayed here, each version fully traced through each eye.
  const WallConfig wall = load_wall(tmp.file("wall.json"));
  const std::vector<WallView> all = wall_views(wall);
  Scene scene(demo_scene());
  const std::vector<ScriptFrame> script = load_script(tmp.file("script.json"), scene.desc(), scene.camera());
  Session replay(scene, kEyeW, kEyeH, 1, RenderMode::Full);
  const Tracer tracer(scene, 3);  // interact_node's default depth
  HeadPose head = wall.head;
  nlohmann::json barrier_stats =
      nlohmann::json::parse(test::read_text(tmp.file("owner") + "/stats.json"))["swap_barrier"];
  int compared = 0;
  for (std::uint64_t version = 1; version <= kLast; ++version) {
    if (version > 1) {
      const ScriptFrame& f = script[version - 2];
      if (f.head) head = *f.head;
      replay.apply(f);
    }
    for (const char* name : {"front", "left"}) {
      nlohmann::json stats = nlohmann::json::parse(test::read_text(tmp.file(name) + "/stats.json"));
      const auto it = std::find_if(stats["versions"].begin(), stats["versions"].end(),
                                   [&](const nlohmann::json& w) { return w["version"] == version; });
      ASSERT_NE(it, stats["versions"].end()) << name << " has no version " << version;
      ASSERT_TRUE(it->contains("shown_ns")) << name << " did not show version " << version;
      char file[40];
      std::snprintf(file, sizeof file, "/shown/shown_v%04llu.png", static_cast<unsigned long long>(version));
      const Image8 shown = read_png(tmp.file(name) + file);
      const bool side_by_side = name == std::string("front");
      ASSERT_EQ(shown.width, side_by_side ? 2 * kEyeW : kEyeW);
      ASSERT_EQ(shown.height, side_by_side ? kEyeH : 2 * kEyeH);
      for (int eye = 0; eye < 2; ++eye) {
        const WallView v = find_output(wall, std::string(name) + (eye ? ".right" : ".left")).views.front();
        ASSERT_EQ((*it)["eyes"][eye]["view"], v.name);
        if ((*it)["eyes"][eye]["mode"] != "split") continue;  // the contract is the split path's
        const Image8 want = to_srgb8(tracer.render(view_camera(wall, v, head), kEyeW, kEyeH));
        const int x0 = side_by_side ? eye * kEyeW : 0, y0 = side_by_side ? 0 : eye * kEyeH;
        EXPECT_LE(max_diff(shown, x0, y0, want), 1) << v.name << " at version " << version;
        // The node's own frame of the version (as a headless view writes it) is the one shown.
        char exr[40];
        std::snprintf(exr, sizeof exr, "/frame_v%04llu_%s.exr", static_cast<unsigned long long>(version),
                      eye ? "right" : "left");
        EXPECT_LE(max_diff(shown, x0, y0, to_srgb8(read_exr(tmp.file(name) + exr))), 1) << v.name;
        ++compared;
      }
    }
    // The barrier saw every view show it, and measured how far apart.
    const auto rec = std::find_if(barrier_stats["versions"].begin(), barrier_stats["versions"].end(),
                                  [&](const nlohmann::json& r) { return r["version"] == version; });
    ASSERT_NE(rec, barrier_stats["versions"].end());
    if (version > 1) {  // before its first Ready, the barrier waits for no one
      EXPECT_EQ((*rec)["shown_ns"].size(), all.size()) << rec->dump();
      EXPECT_TRUE(rec->contains("skew_ms")) << rec->dump();
      std::cout << "wall window: version " << version << " swap skew " << rec->value("skew_ms", -1.0) << " ms\n";
    }
  }
  EXPECT_GE(compared, 2 * 2 * 3);
}

// One view stops answering: the barrier swaps without it, says so, and the other view goes on.
TEST(WallWindow, ASlowViewIsSkippedNotWaitedFor) {
  const OwnedWall w("passive");
  const test::TempDir& tmp = w.tmp;
  const std::string &bus = w.bus, &barrier = w.barrier;
  test::Background owner(w.owner(600, {"--swap-timeout-ms", "100"}));
  auto view = [&](const char* name, const char* until) {
    return std::make_unique<test::Background>(std::vector<std::string>{
        SPLITRAY_INTERACT_NODE, "--headless", "--wall", tmp.file("wall.json"), "--subscribe", bus, "--barrier",
        barrier, "--view", name, "--out", tmp.file(name), "--until-version", until, "--threads", "1"});
  };
  auto fast = view("front.left", std::to_string(kLast).c_str());
  auto slow = view("left.left", "1000");
  // Once the slow view has left version 1 (it said Ready for 1 and 2), it stops answering.
  ASSERT_TRUE(wait_for([&] { return std::filesystem::exists(tmp.file("left.left") + "/frame_v0001.exr"); }))
      << slow->err();
  slow->signal(SIGSTOP);
  const int fast_exit = fast->wait(120.0);
  slow->signal(SIGCONT);
  slow->signal(SIGTERM);
  owner.signal(SIGTERM);
  ASSERT_EQ(fast_exit, 0) << fast->err();
  EXPECT_EQ(slow->wait(30.0), 0) << slow->err();
  ASSERT_EQ(owner.wait(30.0), 0) << owner.err();
  EXPECT_NE(owner.err().find("view 'left.left' was not ready for version"), std::string::npos) << owner.err();
  const nlohmann::json b = nlohmann::json::parse(test::read_text(tmp.file("owner") + "/stats.json"))["swap_barrier"];
  int late = 0;
  for (const auto& r : b["versions"]) late += std::count(r["late"].begin(), r["late"].end(), "left.left");
  EXPECT_EQ(late, 1) << "waited for again before it said Ready: " << b.dump();
  // The fast view showed every version, the last ones without the stopped view.
  const nlohmann::json s = nlohmann::json::parse(test::read_text(tmp.file("front.left") + "/stats.json"));
  std::set<std::uint64_t> shown;
  for (const auto& w : s["versions"])
    if (w.contains("shown_ns")) shown.insert(w["version"].get<std::uint64_t>());
  EXPECT_TRUE(shown.contains(kLast)) << s.dump();
}

// With the owner's CURVE keys the barrier is authenticated as the bus is: a view with the
// owner's public key takes part (its swaps are recorded).
TEST(WallWindow, TheBarrierTakesCurveAsTheBusDoes) {
  const OwnedWall w("passive");
  const protocol::CurveKeys owner_keys = protocol::make_curve_keys(), view_keys = protocol::make_curve_keys();
  protocol::write_curve_keys(w.tmp.file("owner.keys"), owner_keys, true);
  protocol::write_curve_keys(w.tmp.file("owner.pub"), owner_keys, false);
  protocol::write_curve_keys(w.tmp.file("view.keys"), view_keys, true);
  std::vector<std::string> argv = w.owner(300, {"--curve-keys", w.tmp.file("owner.keys")});
  argv[std::find(argv.begin(), argv.end(), "--wait-subscribers") - argv.begin() + 1] = "1";
  test::Background owner(argv);
  test::Background view({SPLITRAY_INTERACT_NODE, "--headless", "--wall", w.tmp.file("wall.json"), "--subscribe", w.bus,
                         "--barrier", w.barrier, "--view", "front.left", "--out", w.tmp.file("v"), "--until-version",
                         std::to_string(kLast), "--threads", "1", "--curve-keys", w.tmp.file("view.keys"),
                         "--curve-bus", w.tmp.file("owner.pub")});
  ASSERT_EQ(view.wait(120.0), 0) << view.err();
  owner.signal(SIGTERM);
  ASSERT_EQ(owner.wait(30.0), 0) << owner.err();
  const nlohmann::json b = nlohmann::json::parse(test::read_text(w.tmp.file("owner") + "/stats.json"))["swap_barrier"];
  int recorded = 0;
  for (const auto& r : b["versions"]) recorded += r["shown_ns"].contains("front.left");
  EXPECT_GE(recorded, 2) << b.dump();
}

// A headless view keeps the frames of the newest --keep-frames versions (a tracked head
// makes 60 a second); its stats.json still lists every version.
TEST(WallWindow, AViewKeepsTheNewestFramesOnly) {
  const OwnedWall w("passive");
  std::vector<std::string> argv = w.owner(300);
  argv[std::find(argv.begin(), argv.end(), "--wait-subscribers") - argv.begin() + 1] = "1";
  test::Background owner(argv);
  test::Background view({SPLITRAY_INTERACT_NODE, "--headless", "--wall", w.tmp.file("wall.json"), "--subscribe", w.bus,
                         "--view", "front.left", "--out", w.tmp.file("v"), "--until-version", std::to_string(kLast),
                         "--threads", "1", "--keep-frames", "2"});
  ASSERT_EQ(view.wait(120.0), 0) << view.err();
  owner.signal(SIGTERM);
  ASSERT_EQ(owner.wait(30.0), 0) << owner.err();
  std::set<std::string> frames;
  for (const auto& f : std::filesystem::directory_iterator(w.tmp.file("v")))
    if (f.path().extension() == ".exr") frames.insert(f.path().filename().string());
  char newest[32], before[32];
  std::snprintf(newest, sizeof newest, "frame_v%04llu.exr", static_cast<unsigned long long>(kLast));
  std::snprintf(before, sizeof before, "frame_v%04llu.exr", static_cast<unsigned long long>(kLast - 1));
  EXPECT_EQ(frames, (std::set<std::string>{before, newest}));
  const nlohmann::json s = nlohmann::json::parse(test::read_text(w.tmp.file("v") + "/stats.json"));
  EXPECT_GE(s["versions"].size(), kLast) << s.dump();
}

// The owner dies: its views say so in one line and exit non-zero, rather than wait forever.
TEST(WallWindow, AViewWhoseOwnerDiesSaysSoAndFails) {
  test::TempDir tmp;
  test::write_text(tmp.file("wall.json"), wall_text("passive", "passive"));
  const std::string bus = endpoint(test::free_port());
  test::Background owner({SPLITRAY_INTERACT_NODE, "--wall", tmp.file("wall.json"), "--publish", bus});
  test::Background view({SPLITRAY_INTERACT_NODE, "--headless", "--wall", tmp.file("wall.json"), "--subscribe", bus,
                         "--view", "front.left", "--out", tmp.file("v"), "--threads", "1"});
  ASSERT_TRUE(wait_for([&] { return !view.running() || view.err().find("wall view") != std::string::npos; }));
  // Time for version 1 (the owner repeats it every 250 ms); it is written as the view leaves.
  std::this_thread::sleep_for(std::chrono::seconds(1));
  owner.signal(SIGKILL);
  EXPECT_EQ(view.wait(60.0), 1) << view.err();
  EXPECT_NE(view.err().find("interact_node: the state owner on " + bus + " has been silent for"), std::string::npos)
      << view.err();
  const nlohmann::json s = nlohmann::json::parse(test::read_text(tmp.file("v") + "/stats.json"));
  EXPECT_EQ(s["versions"].size(), 1u) << "the state it had is written before it leaves";
}

TEST(WallWindow, QuadBufferedStereoWithoutAStereoVisualIsOneLine) {
  if (test::xvfb_run().empty()) GTEST_SKIP() << "no xvfb-run";
  test::TempDir tmp;
  test::write_text(tmp.file("wall.json"), wall_text("quad-buffer", "passive"));
  const auto r = test::run_process(windowed("64x36", {"--wall", tmp.file("wall.json"), "--subscribe",
                                                      endpoint(test::free_port()), "--view", "front"}),
                                   {"DISPLAY", "WAYLAND_DISPLAY"}, 60.0);
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("interact_node: quad-buffered stereo: this display offers no stereo OpenGL visual"),
            std::string::npos)
      << r.err;
}

// The launcher starts a node a screen where it shows both eyes, in windows, with the barrier.
TEST(WallWindow, TheLauncherStartsOneWindowedNodeAScreenWithTheBarrier) {
  const OwnedWall w("side-by-side");
  const nlohmann::json cfg = {
      {"mode", "wall"},
      {"wall", w.tmp.file("wall.json")},
      {"owner", {{"publish", w.bus}, {"barrier", w.barrier}, {"out", w.tmp.file("owner")}}},
      {"precompute",
       {{{"listen", "tcp://127.0.0.1:5560"}, {"views", {"front.left", "front.right"}}},
        {{"listen", "tcp://127.0.0.1:5561"}, {"views", {"left.left", "left.right"}}}}},
      {"views", {{"window", true}}}};
  test::write_text(w.tmp.file("cfg.json"), cfg.dump());
  const std::string launch = std::string(SPLITRAY_SOURCE_DIR) + "/deploy/splitray-launch";
  auto r = test::run_process({"/usr/bin/python3", launch, w.tmp.file("cfg.json"), "--check"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("starts 5 nodes: precompute 0, precompute 1, state owner, view front, view left"),
            std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find("--wait-subscribers 2"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("--view front --barrier " + w.barrier + " --connect tcp://127.0.0.1:5560"), std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find("--barrier " + w.barrier + " --out " + w.tmp.file("owner")), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("--headless"), std::string::npos) << r.out;
  // Both eyes of a window come from one precompute node.
  nlohmann::json split = cfg;
  split["precompute"][0]["views"] = {"front.left", "left.left"};
  split["precompute"][1]["views"] = {"front.right", "left.right"};
  test::write_text(w.tmp.file("cfg.json"), split.dump());
  r = test::run_process({"/usr/bin/python3", launch, w.tmp.file("cfg.json"), "--check"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("screen 'front' shows both eyes in one window: one precompute node serves both"),
            std::string::npos)
      << r.err;
}

TEST(WallWindow, MonitorsAndStereoModesInTheWallFile) {
  const WallConfig wall = parse_wall(wall_text("side-by-side", "passive"), "w.json");
  EXPECT_EQ(wall.screens[0].monitor, "0");
  EXPECT_EQ(wall.screens[0].stereo, StereoMode::SideBySide);
  EXPECT_EQ(wall.screens[1].monitor, "");
  const WallOutput both = find_output(wall, "front");
  ASSERT_EQ(both.views.size(), 2u);
  EXPECT_EQ(both.views[0].name, "front.left");
  EXPECT_EQ(both.layout, StereoMode::SideBySide);
  EXPECT_EQ(find_output(wall, "front.right").views.size(), 1u);  // one eye alone, headless
  EXPECT_EQ(find_output(wall, "left.left").layout, StereoMode::Passive);
  try {
    find_output(wall, "left");  // passive: an eye a node
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("left.right, front (both eyes))"), std::string::npos) << e.what();
  }
  for (const auto& [text, why] : std::vector<std::pair<std::string, std::string>>{
           {wall_text("sideways", "passive"), "'stereo' must be"},
           {R"({"screens": [{"name": "a", "lower_left": [0,0,0], "lower_right": [1,0,0], "upper_left": [0,1,0],
                 "stereo": "top-bottom"}], "head": {"position": [0.5, 0.5, 2]}})", "needs the wall's \"stereo\""},
           {R"({"screens": [{"name": "a", "lower_left": [0,0,0], "lower_right": [1,0,0], "upper_left": [0,1,0],
                 "monitor": -1}], "head": {"position": [0.5, 0.5, 2]}})", "'monitor' must be"}}) {
    try {
      parse_wall(text, "w.json");
      ADD_FAILURE() << text;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(why), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace splitray
