// Both nodes as real processes over real sockets and real shared memory: scripted
// sessions whose exact frames equal the full trace, restarts of either node, bad
// messages, and a link with latency. Every process a test starts is stopped at its end.
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/image.h"
#include "protocol/messages.h"
#include "protocol/peer.h"
#include "core/scene_builders.h"
#include "tests/test_util.h"
#include "protocol/zmq_link.h"

namespace splitray {
namespace {

using test::frame_file;
using test::kInteract;
using test::kPrecompute;
using test::kProxy;
using test::precompute_args;
using test::stats_of;
constexpr const char* kTwoProcessSize = "80x45";

// A script that selects the door, then moves it and the camera with many quiet frames in
// between, so that the precompute node's frames have time to arrive.
std::string door_script(int quiet) {
  nlohmann::json frames = nlohmann::json::array();
  auto pause = [&] {
    for (int i = 0; i < quiet; ++i) frames.push_back(nlohmann::json::object());
  };
  frames.push_back({{"select", {"door"}}});
  pause();
  frames.push_back({{"rotate", {{"object", "door"}, {"axis", {0, 1, 0}}, {"deg", 25}, {"pivot", {0.7, 0.4, 0.9}}}}});
  pause();
  frames.push_back({{"camera", {{"eye", {5.2, 2.8, 7.2}}}}});
  pause();
  frames.push_back({{"translate", {{"object", "door"}, {"by", {0.05, 0.0, 0.1}}}}});
  pause();
  return nlohmann::json{{"frames", frames}}.dump();
}

int count_source(const nlohmann::json& stats, const std::string& source) {
  int n = 0;
  for (const auto& f : stats["frames"]) n += f["source"] == source && f["mode"] == "split";
  return n;
}

// Runs the script fully (the reference) and compares every exact frame of `dir` with it:
// the split frames and the full traces (warped frames, while the camera waits for its
// precompute, approximate; their error is the warp benchmark's business). More than half
// of them must be exact, or more than `least_exact` where given.
void expect_frames_exact(const test::TempDir& tmp, const std::string& script, const std::string& dir, int frames,
                         const std::string& depth = {}, int least_exact = -1) {
  const std::string full = tmp.file("full");
  std::vector<std::string> args = {kInteract, "--headless", "--size", kTwoProcessSize, "--script",  script,
                                   "--out",   full,         "--mode", "full",          "--max-spp", "1"};
  if (!depth.empty()) args.insert(args.end(), {"--depth", depth});  // else both sides' default
  const auto r = test::run_process(args);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto stats = nlohmann::json::parse(test::read_text(dir + "/stats.json"))["frames"];
  int exact = 0;
  for (int i = 0; i < frames; ++i) {
    if (stats[i]["mode"] == "warped") continue;
    ++exact;
    EXPECT_LE(max_abs_diff(read_exr(frame_file(dir, i)), read_exr(frame_file(full, i))), 1e-4f) << "frame " << i;
  }
  EXPECT_GT(exact, least_exact < 0 ? frames / 2 : least_exact);
}

std::vector<std::string> interact_args(const std::string& endpoint, const std::string& script, const std::string& out,
                                       int min_frame_ms, const std::string& shm = {}) {
  std::vector<std::string> a = {
      kInteract, "--headless", "--size", kTwoProcessSize, "--script", script, "--out", out, "--connect",
      endpoint, "--min-frame-ms", std::to_string(min_frame_ms),
      // These tests are the link's: no speculative precomputes (tests/test_speculative.cpp
      // has those) to stand between a state and its frame on a slow host.
      "--no-hints", "--max-spp", "1"};
  if (!shm.empty()) a.insert(a.end(), {"--shm", shm});
  return a;
}

// After whatever a test threw at the precompute node: a real session still gets frames.
void expect_a_session_works(const test::TempDir& tmp, const std::string& endpoint) {
  const std::string script = tmp.file("session.json"), out = tmp.file("session");
  // Long enough for the first frame to come under a sanitizer on a loaded host.
  test::write_text(script, door_script(16));
  const auto r = test::run_process(interact_args(endpoint, script, out, 60));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_GT(count_source(stats_of(out), "tcp"), 5);
}

void stop(test::Background& p) {
  p.signal(SIGTERM);
  EXPECT_EQ(p.wait(10.0), 0) << p.err();
}

TEST(TwoProcess, TcpSessionFramesEqualTheFullTrace) {
  test::TempDir tmp;
  const std::string script = tmp.file("s.json"), out = tmp.file("tcp");
  test::write_text(script, door_script(12));
  const std::string endpoint = "tcp://127.0.0.1:" + std::to_string(test::free_port());
  test::Background pre(precompute_args(endpoint));
  const auto r = test::run_process(interact_args(endpoint, script, out, 40));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  stop(pre);
  const auto stats = stats_of(out);
  EXPECT_GT(count_source(stats, "tcp"), 10) << stats.dump();
  expect_frames_exact(tmp, script, out, static_cast<int>(stats["frames"].size()));
  EXPECT_NE(pre.err().find("joined"), std::string::npos) << pre.err();
  // Both ends counted what crossed: the precompute node's counters arrived in its stats.
  EXPECT_GT(stats["link"]["frames"].get<int>(), 0);
  EXPECT_EQ(stats["link"]["dropped_invalid"], 0);
  ASSERT_TRUE(stats["link"].contains("precompute_node")) << stats["link"].dump();
  EXPECT_GT(stats["link"]["precompute_node"]["frames_sent"].get<int>(), 0);
}

// At rest the precompute node is idle: it traces the refinement passes, and the image
// shown after them is the same as passes traced here. A move of O ends the rest (its
// passes are stale); the next rest's passes are of the moved scene.
TEST(TwoProcess, AtRestThePrecomputeNodeTracesTheRefinementPasses) {
  test::TempDir tmp;
  nlohmann::json frames = nlohmann::json::array();
  frames.push_back({{"select", {"door"}}});
  for (int i = 0; i < 25; ++i) frames.push_back(nlohmann::json::object());
  frames.push_back({{"rotate", {{"object", "door"}, {"axis", {0, 1, 0}}, {"deg", 25}, {"pivot", {0.7, 0.4, 0.9}}}}});
  for (int i = 0; i < 40; ++i) frames.push_back(nlohmann::json::object());
  const std::string script = tmp.file("s.json"), out = tmp.file("tcp"), full = tmp.file("full");
  test::write_text(script, nlohmann::json{{"frames", frames}}.dump());
  const std::string endpoint = "tcp://127.0.0.1:" + std::to_string(test::free_port());
  test::Background pre(precompute_args(endpoint));
  std::vector<std::string> args = interact_args(endpoint, script, out, 30);
  args.back() = "16";  // --max-spp
  const auto r = test::run_process(args);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  stop(pre);
  const auto stats = stats_of(out);
  EXPECT_GT(stats["link"]["passes"].get<int>(), 5) << stats["link"].dump();
  const int last = static_cast<int>(frames.size()) - 1;
  ASSERT_EQ(stats["frames"][last]["spp"], 16) << stats["frames"].dump();
  EXPECT_NE(pre.err().find("refinement passes"), std::string::npos);
  // The reference: the same script traced here alone, refined to 16 as well.
  const auto ref = test::run_process({kInteract, "--headless", "--size", kTwoProcessSize, "--script", script,
                                      "--out", full, "--mode", "full", "--max-spp", "16"});
  ASSERT_EQ(ref.exit_code, 0) << ref.err;
  ASSERT_EQ(stats_of(full)["frames"][last]["spp"], 16);
  EXPECT_LE(max_abs_diff(read_exr(frame_file(out, last)), read_exr(frame_file(full, last))), 1e-4f);
}

TEST(TwoProcess, ShmSessionFramesEqualTheFullTrace) {
  test::TempDir tmp;
  const std::string script = tmp.file("s.json"), out = tmp.file("shm");
  test::write_text(script, door_script(12));
  const std::string endpoint = "ipc://" + tmp.file("link");
  const std::string shm = "/splitray-test-" + std::to_string(::getpid());
  {
    test::Background pre(precompute_args(endpoint, shm));
    const auto r = test::run_process(interact_args(endpoint, script, out, 40, shm));
    ASSERT_EQ(r.exit_code, 0) << r.err;
    stop(pre);
  }
  const auto stats = stats_of(out);
  EXPECT_GT(count_source(stats, "shm"), 10) << stats.dump();
  expect_frames_exact(tmp, script, out, static_cast<int>(stats["frames"].size()));
  EXPECT_FALSE(std::filesystem::exists("/dev/shm" + shm)) << "the ring outlived its writer";
}

// Deep sparse trees over both transports: frames received over tcp (lz4) at depth 8 and
// over shared memory (read in place) at depth 5 equal the full trace.
TEST(TwoProcess, DeepTreesOverTcpAndShmEqualTheFullTrace) {
  for (const auto& [transport, depth] : {std::pair{std::string("tcp"), "8"}, std::pair{std::string("shm"), "5"}}) {
    SCOPED_TRACE(transport);
    test::TempDir tmp;
    const std::string script = tmp.file("s.json"), out = tmp.file("o");
    test::write_text(script, door_script(12));
    const std::string endpoint =
        transport == "tcp" ? "tcp://127.0.0.1:" + std::to_string(test::free_port()) : "ipc://" + tmp.file("link");
    const std::string shm = transport == "shm" ? "/splitray-test-deep-" + std::to_string(::getpid()) : "";
    {
      test::Background pre(precompute_args(endpoint, shm));
      std::vector<std::string> args = interact_args(endpoint, script, out, 40, shm);
      args.insert(args.end(), {"--depth", depth});
      const auto r = test::run_process(args);
      ASSERT_EQ(r.exit_code, 0) << r.err;
      stop(pre);
    }
    const auto stats = stats_of(out);
    EXPECT_GT(count_source(stats, transport), 10) << stats.dump();
    expect_frames_exact(tmp, script, out, static_cast<int>(stats["frames"].size()), depth);
  }
}

TEST(TwoProcess, PrecomputeNodeKilledAndRestartedMidScript) {
  test::TempDir tmp;
  const std::string script = tmp.file("s.json"), out = tmp.file("o");
  test::write_text(script, door_script(20));
  const std::string endpoint = "tcp://127.0.0.1:" + std::to_string(test::free_port());
  auto pre = std::make_unique<test::Background>(precompute_args(endpoint));
  test::Background inter(interact_args(endpoint, script, out, 40));
  std::this_thread::sleep_for(std::chrono::milliseconds(1200));
  pre->signal(SIGKILL);
  EXPECT_EQ(pre->wait(5.0), -1);
  std::this_thread::sleep_for(std::chrono::milliseconds(400));
  pre = std::make_unique<test::Background>(precompute_args(endpoint));
  ASSERT_EQ(inter.wait(120.0), 0) << inter.err();
  stop(*pre);
  const auto stats = stats_of(out);
  const auto& frames = stats["frames"];
  // After the restart the session is exact again: frames of the last part came over tcp.
  int late_tcp = 0;
  for (std::size_t i = frames.size() - 20; i < frames.size(); ++i) late_tcp += frames[i]["source"] == "tcp";
  EXPECT_GT(late_tcp, 5) << stats.dump();
  expect_frames_exact(tmp, script, out, static_cast<int>(frames.size()));
}

// Row bands: one view served by two precompute nodes, each a band of its tile rows; the
// G-buffers assembled of their frames serve the split path exactly as one node's.
TEST(TwoProcess, RowBandsFromTwoNodesEqualTheFullTrace) {
  test::TempDir tmp;
  const std::string script = tmp.file("s.json"), out = tmp.file("bands");
  test::write_text(script, door_script(12));
  const std::string top = "tcp://127.0.0.1:" + std::to_string(test::free_port());
  const std::string bottom = "tcp://127.0.0.1:" + std::to_string(test::free_port());
  test::Background pre_top(precompute_args(top)), pre_bottom(precompute_args(bottom));
  const auto r = test::run_process(interact_args(top + "," + bottom, script, out, 40));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  stop(pre_top);
  stop(pre_bottom);
  const auto stats = stats_of(out);
  EXPECT_GT(count_source(stats, "tcp"), 10) << stats.dump();
  EXPECT_GT(stats["link"]["assembled"].get<int>(), 0) << stats["link"].dump();
  EXPECT_EQ(stats["link"]["dropped_invalid"], 0);
  expect_frames_exact(tmp, script, out, static_cast<int>(stats["frames"].size()));
  // Each node computed frames, of its band (a frame of another size is dropped and said).
  for (const auto* p : {&pre_top, &pre_bottom}) EXPECT_NE(p->err().find("joined"), std::string::npos) << p->err();
  EXPECT_EQ(r.err.find("not the band asked for"), std::string::npos) << r.err;
}

// A band's node that dies: the view falls back as with its one node gone (warped or traced
// here, exact where not warped), and says so once.
TEST(TwoProcess, ARowBandNodeKilledMidScript) {
  test::TempDir tmp;
  const std::string script = tmp.file("s.json"), out = tmp.file("o");
  test::write_text(script, door_script(30));
  const std::string top = "tcp://127.0.0.1:" + std::to_string(test::free_port());
  const std::string bottom = "tcp://127.0.0.1:" + std::to_string(test::free_port());
  test::Background pre_top(precompute_args(top));
  auto pre_bottom = std::make_unique<test::Background>(precompute_args(bottom));
  test::Background inter(interact_args(top + "," + bottom, script, out, 60));
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  pre_bottom->signal(SIGKILL);
  EXPECT_EQ(pre_bottom->wait(5.0), -1);
  ASSERT_EQ(inter.wait(120.0), 0) << inter.err();
  stop(pre_top);
  const std::string err = inter.err();
  const std::string said = "went silent (a row band, at " + bottom + ")";
  ASSERT_NE(err.find(said), std::string::npos) << err;
  EXPECT_EQ(err.find(said), err.rfind(said)) << err;
  // After the camera moves the last assembled G-buffer is warped, as with one node gone.
  const auto stats = stats_of(out);
  expect_frames_exact(tmp, script, out, static_cast<int>(stats["frames"].size()), {}, 20);
}

TEST(TwoProcess, InteractNodeRestartsAgainstARunningPrecomputeNode) {
  test::TempDir tmp;
  const std::string script = tmp.file("s.json");
  // Long enough for the first frame to come under a sanitizer on a loaded host, the
  // precompute node perhaps still busy with a candidate for the first run's selection.
  test::write_text(script, door_script(16));
  const std::string endpoint = "tcp://127.0.0.1:" + std::to_string(test::free_port());
  test::Background pre(precompute_args(endpoint));
  for (const char* run : {"a", "b"}) {
    const auto r = test::run_process(interact_args(endpoint, script, tmp.file(run), 60));
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_GT(count_source(stats_of(tmp.file(run)), "tcp"), 5) << run;
  }
  EXPECT_TRUE(pre.running());
  stop(pre);
}

TEST(TwoProcess, BadMessagesAreDroppedAndThePrecomputeNodeCarriesOn) {
  test::TempDir tmp;
  const std::string endpoint = "tcp://127.0.0.1:" + std::to_string(test::free_port());
  test::Background pre(precompute_args(endpoint));
  {
    protocol::DealerLink raw(endpoint);
    const auto demo_hash = protocol::scene_hash(demo_scene());
    const auto hello = protocol::encode(protocol::Hello{protocol::kVersion, protocol::Role::Interact, demo_hash, "t"});
    // Until the link is up, sends are dropped: repeat the first until it is logged.
    const std::vector<std::uint8_t> garbage = {1, 2, 3};
    for (int attempt = 0; attempt < 200 && pre.err().find("dropped") == std::string::npos; ++attempt) {
      raw.send(garbage);
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    const std::vector<std::vector<std::uint8_t>> bad = {
        std::vector<std::uint8_t>(hello.begin(), hello.begin() + 9),  // truncated
        protocol::encode(protocol::Hello{protocol::kVersion + 1, protocol::Role::Interact, demo_hash, "t"}),
        protocol::encode(protocol::Hello{protocol::kVersion, protocol::Role::Interact, demo_hash ^ 1, "t"}),
        // Oversized: the socket refuses it before it is read (kMaxMessageBytes).
        std::vector<std::uint8_t>(protocol::kMaxMessageBytes + 1, 0x5a),
    };
    for (const auto& b : bad) raw.send(b);
    for (int i = 0; i < 250 && pre.err().find("refused") == std::string::npos; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
  }
  ASSERT_TRUE(pre.running()) << pre.err();
  expect_a_session_works(tmp, endpoint);
  stop(pre);
  const std::string log = pre.err();
  EXPECT_NE(log.find("dropped"), std::string::npos) << log;
  EXPECT_NE(log.find("refused"), std::string::npos) << log;
}

TEST(TwoProcess, InteractNodeSurvivesAPeerThatSendsGarbage) {
  test::TempDir tmp;
  const std::string endpoint = "tcp://127.0.0.1:" + std::to_string(test::free_port());
  protocol::RouterLink fake(endpoint);
  const std::string script = tmp.file("s.json"), out = tmp.file("o");
  test::write_text(script, door_script(10));
  test::Background inter(interact_args(endpoint, script, out, 20));
  int answered = 0;
  const auto hello_wrong_scene =
      protocol::encode(protocol::Hello{protocol::kVersion, protocol::Role::Precompute, 42, "fake"});
  while (inter.running()) {
    auto msg = fake.receive(std::chrono::milliseconds(20));
    if (!msg) continue;
    ++answered;
    fake.send(msg->peer, std::vector<std::uint8_t>{0xde, 0xad, 0xbe, 0xef});
    fake.send(msg->peer, hello_wrong_scene);
  }
  EXPECT_EQ(inter.wait(1.0), 0) << inter.err();
  EXPECT_GT(answered, 0);
  EXPECT_NE(inter.err().find("dropped"), std::string::npos) << inter.err();
  EXPECT_NE(inter.err().find("scene"), std::string::npos) << inter.err();
  // Without a usable precompute node every frame is its own full trace: still exact.
  expect_frames_exact(tmp, script, out, static_cast<int>(stats_of(out)["frames"].size()));
}

TEST(TwoProcess, LinkWithLatency) {
  for (int delay : {50, 150}) {
    test::TempDir tmp;
    const std::string script = tmp.file("s.json"), out = tmp.file("o");
    test::write_text(script, door_script(14));
    const int pre_port = test::free_port();
    test::Background pre(precompute_args("tcp://127.0.0.1:" + std::to_string(pre_port)));
    const int proxy_port = test::free_port();
    test::Background proxy({kProxy, "--listen", std::to_string(proxy_port), "--to", std::to_string(pre_port),
                            "--delay-ms", std::to_string(delay), "--max-seconds", "120"});
    const auto r = test::run_process(interact_args("tcp://127.0.0.1:" + std::to_string(proxy_port), script, out, 40));
    ASSERT_EQ(r.exit_code, 0) << r.err;
    stop(pre);
    const auto stats = stats_of(out);
    double max_age = 0.0;
    for (const auto& f : stats["frames"])
      if (f["source"] == "tcp") max_age = std::max(max_age, f["frame_age_ms"].get<double>());
    EXPECT_GT(count_source(stats, "tcp"), 3) << "delay " << delay << ": " << stats.dump();
    EXPECT_GE(max_age, delay) << "delay " << delay;
    expect_frames_exact(tmp, script, out, static_cast<int>(stats["frames"].size()));
  }
}

}  // namespace
}  // namespace splitray

namespace splitray {
namespace {

// Runs a command, quietly; true if it exited 0.
bool sh(const std::vector<std::string>& argv) { return test::run_process(argv, {}, 30.0).exit_code == 0; }

// A network namespace of the test's own, loopback only, removed at the end.
struct Namespace {
  std::string name;
  bool made = false;
  explicit Namespace(std::string n = "splitray-test-" + std::to_string(::getpid())) : name(std::move(n)) {
    made = ::geteuid() == 0 && sh({"/usr/sbin/ip", "netns", "add", name});
  }
  Namespace(const Namespace&) = delete;
  Namespace& operator=(const Namespace&) = delete;
  ~Namespace() {
    if (made) sh({"/usr/sbin/ip", "netns", "del", name});
  }
  std::vector<std::string> exec(std::vector<std::string> argv) const {
    argv.insert(argv.begin(), {"/usr/sbin/ip", "netns", "exec", name});
    return argv;
  }
};

TEST(TwoProcess, BandwidthLimitedLinkInANamespace) {
  Namespace ns;
  if (!ns.made) GTEST_SKIP() << "needs root and ip netns";
  // tbf limits loopback inside the namespace; its burst must exceed the 64 KiB MTU.
  ASSERT_TRUE(sh(ns.exec({"/usr/sbin/ip", "link", "set", "lo", "up"})));
  ASSERT_TRUE(sh(ns.exec({"/usr/sbin/tc", "qdisc", "add", "dev", "lo", "root", "tbf", "rate", "200mbit", "burst",
                          "256kb", "latency", "100ms"})));
  test::TempDir tmp;
  const std::string script = tmp.file("s.json"), out = tmp.file("o");
  test::write_text(script, door_script(12));
  const std::string endpoint = "tcp://127.0.0.1:" + std::to_string(test::free_port());
  test::Background pre(ns.exec(precompute_args(endpoint)));
  const auto r = test::run_process(ns.exec(interact_args(endpoint, script, out, 40)));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  stop(pre);
  const auto stats = stats_of(out);
  EXPECT_GT(count_source(stats, "tcp"), 10) << stats.dump();
  expect_frames_exact(tmp, script, out, static_cast<int>(stats["frames"].size()));
}

}  // namespace
}  // namespace splitray

namespace splitray {
namespace {

// A raw interact node on the demo: says hello, grants `credit`, and sends states.
class RawPeer {
 public:
  explicit RawPeer(const std::string& endpoint) : link_(endpoint) {
    ok_ = test::handshake(link_);
    link_.send(protocol::encode(protocol::Credit{8}));
  }
  bool ok() const { return ok_; }

  // A state of the demo's camera at `width` x `height`, depth 3.
  protocol::ViewStateMsg state(std::uint64_t version, int width, int height, bool navigation) const {
    protocol::ViewStateMsg s;
    s.version = version;
    s.views.push_back({0, demo_.camera, width, height});
    s.depth = 3;
    s.navigation = navigation;
    for (const auto& o : demo_.objects) s.transforms.push_back(o.transform);
    return s;
  }
  template <class M>
  void send(const M& m) { link_.send(protocol::encode(m)); }

  // Frames (their state versions) and passes (0) in the order they come, until `until`
  // holds of them or two minutes pass; heartbeats meanwhile, as an interact node sends
  // them (a precompute under a sanitizer can take longer than a peer's silence).
  template <class Until>
  std::vector<std::uint64_t> receive(Until&& until) {
    std::vector<std::uint64_t> got;
    for (int i = 0; i < 6000 && !until(got); ++i) {
      if (const auto beat = beats_.due(protocol::PeerClock::now())) send(*beat);
      for (auto r = link_.receive(std::chrono::milliseconds(20)); r; r = link_.receive(std::chrono::milliseconds(0))) {
        const auto msg = protocol::decode(r->bytes, test::demo_limits());
        if (const auto* f = std::get_if<protocol::FrameMsg>(&msg)) got.push_back(f->state_version);
        if (std::holds_alternative<protocol::PassMsg>(msg)) got.push_back(0);
      }
    }
    return got;
  }

 private:
  SceneDesc demo_ = demo_scene();
  protocol::DealerLink link_;
  protocol::Heartbeats beats_;
  bool ok_ = false;
};

// The camera stops: the state asked for then (not a navigation one) cancels the navigation
// precompute in flight, so that the exact frame comes after its own precompute only. Its
// frame is the first, and none of the cancelled state's ever comes.
TEST(TwoProcess, AStopCancelsTheNavigationPrecomputeInFlight) {
  const std::string endpoint = "tcp://127.0.0.1:" + std::to_string(test::free_port());
  test::Background pre(precompute_args(endpoint));
  RawPeer peer(endpoint);
  ASSERT_TRUE(peer.ok()) << pre.err();
  // Seconds on one thread here, cancelled at the stop: surely in flight when the stop
  // comes, and costing only the time until then.
  peer.send(peer.state(1, 1920, 1080, true));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  peer.send(peer.state(2, 64, 36, false));
  const auto got = peer.receive([](const auto& got) { return !got.empty(); });
  stop(pre);
  EXPECT_EQ(got, std::vector<std::uint64_t>{2}) << pre.err();
  EXPECT_NE(pre.err().find(" 1 navigation frames cancelled by a stop"), std::string::npos) << pre.err();
}

// The view moves while the precompute node traces a refinement pass (a full trace): the
// new state cancels the pass, and its frame comes before any pass.
TEST(TwoProcess, AMoveCancelsTheRefinementPassInFlight) {
  const std::string endpoint = "tcp://127.0.0.1:" + std::to_string(test::free_port());
  test::Background pre(precompute_args(endpoint));
  RawPeer peer(endpoint);
  ASSERT_TRUE(peer.ok()) << pre.err();
  const protocol::ViewStateMsg rest_state = peer.state(1, 1280, 720, false);
  peer.send(rest_state);
  ASSERT_EQ(peer.receive([](const auto& got) { return !got.empty(); }), std::vector<std::uint64_t>{1}) << pre.err();
  peer.send(protocol::RestMsg{1, 1, rest_state.transforms, 16});
  // A pass at 1280x720, depth 3, on one thread: about a second here (as long as the
  // state's precompute before it), in flight when the move comes.
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  // The new state alone (an interact node also ends the rest, which drops a pass not yet
  // sent): a pass traced to its end would be sent before the state's frame.
  peer.send(peer.state(2, 64, 36, true));
  const auto got = peer.receive([](const auto& got) { return !got.empty(); });
  stop(pre);
  EXPECT_EQ(got, std::vector<std::uint64_t>{2}) << pre.err();
  EXPECT_NE(pre.err().find(" 1 passes cancelled by a move"), std::string::npos) << pre.err();
}

TEST(TwoProcess, AViewStateTooBigIsRefusedAndThePrecomputeNodeCarriesOn) {
  test::TempDir tmp;
  const std::string endpoint = "tcp://127.0.0.1:" + std::to_string(test::free_port());
  test::Background pre(precompute_args(endpoint));
  const SceneDesc demo = demo_scene();
  protocol::DealerLink raw(endpoint);
  const auto hello =
      protocol::encode(protocol::Hello{protocol::kVersion, protocol::Role::Interact, protocol::scene_hash(demo), "t"});
  protocol::ViewStateMsg huge;
  huge.version = 1;
  huge.views.push_back({0, demo.camera, 16384, 16384});
  huge.depth = kMaxDepth;
  for (const auto& o : demo.objects) huge.transforms.push_back(o.transform);
  bool refused = false;
  for (int attempt = 0; attempt < 200 && !refused; ++attempt) {
    raw.send(hello);
    raw.send(protocol::encode(huge));
    for (auto r = raw.receive(std::chrono::milliseconds(20)); r; r = raw.receive(std::chrono::milliseconds(0))) {
      const auto msg = protocol::decode(r->bytes, {.object_count = demo.objects.size(),
                                                   .light_count = static_cast<int>(demo.lights.size()),
                                                   .scene_hash = protocol::scene_hash(demo)});
      if (const auto* e = std::get_if<protocol::ErrorMsg>(&msg)) refused = e->message.find("MiB") != std::string::npos;
    }
  }
  EXPECT_TRUE(refused) << pre.err();
  EXPECT_TRUE(pre.running());
  expect_a_session_works(tmp, endpoint);
  stop(pre);
  // Refused when it arrived, before any work.
  EXPECT_NE(pre.err().find("refused a peer"), std::string::npos) << pre.err();
}

}  // namespace
}  // namespace splitray

namespace splitray {
namespace {

TEST(TwoProcess, CurveAuthenticatesTheLink) {
  test::TempDir tmp;
  for (const char* who : {"server", "client", "stranger"})
    ASSERT_EQ(test::run_process({kPrecompute, "--make-keys", tmp.file(who)}).exit_code, 0);
  const std::string endpoint = "tcp://127.0.0.1:" + std::to_string(test::free_port());
  auto args = precompute_args(endpoint);
  args.insert(args.end(), {"--curve-keys", tmp.file("server"), "--curve-allow", tmp.file("client.pub")});
  test::Background pre(args);
  const std::string script = tmp.file("s.json");
  test::write_text(script, door_script(16));  // long enough under a sanitizer, as above
  auto run = [&](const std::string& out, const std::vector<std::string>& extra) {
    auto a = interact_args(endpoint, script, tmp.file(out), 60);
    a.insert(a.end(), extra.begin(), extra.end());
    const auto r = test::run_process(a);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return count_source(stats_of(tmp.file(out)), "tcp");
  };
  EXPECT_GT(run("out_ok", {"--curve-keys", tmp.file("client"), "--curve-server", tmp.file("server.pub")}), 5);
  // Keys the server does not know, or none: refused, and the session renders on its own.
  EXPECT_EQ(run("out_stranger", {"--curve-keys", tmp.file("stranger"), "--curve-server", tmp.file("server.pub")}), 0);
  EXPECT_EQ(run("out_plain", {}), 0);
  stop(pre);
  EXPECT_NE(pre.err().find("unknown CURVE key"), std::string::npos) << pre.err();
  EXPECT_NE(pre.err().find("handshake"), std::string::npos) << pre.err();
  // The secret stays out of the public file.
  EXPECT_EQ(test::read_text(tmp.file("server.pub")).find("secret"), std::string::npos);
}

}  // namespace
}  // namespace splitray

namespace splitray {
namespace {

// Two hosts of the test's own: network namespaces joined by a veth pair with addresses
// that exist only inside them, the precompute side's link limited by tbf.
struct TwoHosts {
  const std::string tag = std::to_string(::getpid() % 100000);
  Namespace a{"srhost-a-" + tag}, b{"srhost-b-" + tag};
  bool up = false;
  TwoHosts() {
    const std::string va = "sra" + tag, vb = "srb" + tag;
    up = a.made && b.made && sh({"/usr/sbin/ip", "link", "add", va, "type", "veth", "peer", "name", vb}) &&
         sh({"/usr/sbin/ip", "link", "set", va, "netns", a.name}) &&
         sh({"/usr/sbin/ip", "link", "set", vb, "netns", b.name}) &&
         sh(a.exec({"/usr/sbin/ip", "addr", "add", "10.213.0.1/24", "dev", va})) &&
         sh(b.exec({"/usr/sbin/ip", "addr", "add", "10.213.0.2/24", "dev", vb})) &&
         sh(a.exec({"/usr/sbin/ip", "link", "set", va, "up"})) && sh(b.exec({"/usr/sbin/ip", "link", "set", vb, "up"})) &&
         sh(a.exec({"/usr/sbin/ip", "link", "set", "lo", "up"})) && sh(b.exec({"/usr/sbin/ip", "link", "set", "lo", "up"})) &&
         sh(a.exec({"/usr/sbin/tc", "qdisc", "add", "dev", va, "root", "tbf", "rate", "500mbit", "burst", "256kb",
                    "latency", "100ms"}));
  }
};

TEST(TwoProcess, TwoHostsInNamespacesWithCurveTbfAndDelay) {
  TwoHosts hosts;
  if (!hosts.up) GTEST_SKIP() << "needs root, ip netns and veth";
  test::TempDir tmp;
  for (const char* who : {"server", "client"})
    ASSERT_EQ(test::run_process({kPrecompute, "--make-keys", tmp.file(who)}).exit_code, 0);
  auto pre_args = precompute_args("tcp://10.213.0.1:5560");
  pre_args.insert(pre_args.end(), {"--allow-remote", "--curve-keys", tmp.file("server"), "--curve-allow",
                                   tmp.file("client.pub")});
  test::Background pre(hosts.a.exec(pre_args));
  // On the interact host, a delay proxy in front of the link: 20 ms each way.
  test::Background proxy(hosts.b.exec({kProxy, "--listen", "7000", "--to", "10.213.0.1:5560", "--delay-ms", "20",
                                       "--max-seconds", "120"}));
  const std::string script = tmp.file("s.json");
  test::write_text(script, door_script(10));
  auto run = [&](const std::string& out, const std::vector<std::string>& extra) {
    auto a = interact_args("tcp://127.0.0.1:7000", script, tmp.file(out), 40);
    a.insert(a.end(), extra.begin(), extra.end());
    const auto r = test::run_process(hosts.b.exec(a));
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return stats_of(tmp.file(out));
  };
  const auto with_key = run("out_key", {"--curve-keys", tmp.file("client"), "--curve-server", tmp.file("server.pub")});
  EXPECT_GT(count_source(with_key, "tcp"), 5) << with_key.dump();
  expect_frames_exact(tmp, script, tmp.file("out_key"), static_cast<int>(with_key["frames"].size()));
  EXPECT_EQ(count_source(run("out_nokey", {}), "tcp"), 0);
  stop(pre);
  EXPECT_NE(pre.err().find("handshake"), std::string::npos) << pre.err();
}

}  // namespace
}  // namespace splitray
