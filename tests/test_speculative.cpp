// Speculative precomputes with a real precompute node: the interact node hints the
// selections likely next, the precompute node computes their G-buffers while it has
// nothing requested, and a click that hits one is served at once, exactly; a candidate
// that no longer serves (the camera moved) is refused by the state checks; and a
// requested state never waits behind more than the one candidate being computed.
#include <signal.h>

#include <chrono>
#include <cstdio>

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

using test::demo_limits;
using test::frame_file;
using test::handshake;
using test::kInteract;
using test::kPrecompute;
using test::stats_of;
constexpr const char* kSpecSize = "80x45";
constexpr int kWidth = 80, kHeight = 45;

void quiet(nlohmann::json& frames, int n) {
  for (int i = 0; i < n; ++i) frames.push_back(nlohmann::json::object());
}

struct SessionRun {
  nlohmann::json stats;
  std::string out, precompute_log;
};

// The script against a precompute node over tcp, with time between frames for its work.
SessionRun run_two_process(const test::TempDir& tmp, const std::string& script, const std::string& name) {
  const std::string endpoint = "tcp://127.0.0.1:" + std::to_string(test::free_port());
  test::Background pre({kPrecompute, "--scene", "demo", "--listen", endpoint, "--threads", "1"});
  const std::string out = tmp.file(name);
  const auto r = test::run_process({kInteract, "--headless", "--size", kSpecSize, "--script", script, "--out",
                                    out, "--connect", endpoint, "--min-frame-ms", "40", "--max-spp", "1"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  pre.signal(SIGTERM);
  EXPECT_EQ(pre.wait(10.0), 0) << pre.err();
  return {stats_of(out), out, pre.err()};
}

// Every frame but the warped ones equals the full trace of the same script.
void expect_exact(const test::TempDir& tmp, const std::string& script, const SessionRun& run) {
  const std::string full = tmp.file("full");
  const auto r = test::run_process({kInteract, "--headless", "--size", kSpecSize, "--script", script, "--out",
                                    full, "--mode", "full", "--max-spp", "1"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto& frames = run.stats["frames"];
  for (std::size_t i = 0; i < frames.size(); ++i) {
    if (frames[i]["mode"] == "warped") continue;
    EXPECT_LE(max_abs_diff(read_exr(frame_file(run.out, static_cast<int>(i))),
                           read_exr(frame_file(full, static_cast<int>(i)))),
              1e-4f)
        << "frame " << i << ": " << frames[i].dump();
  }
}

// The door selected, the pointer on the glass ball long enough for its candidate, then
// `click` (the ball selected, maybe with more), `after` frames and `rest` quiet ones.
// Runs it against a precompute node; returns the run and the click's frame index.
std::pair<SessionRun, int> hover_then_click(const test::TempDir& tmp, nlohmann::json click,
                                            const nlohmann::json& after, std::string* script_path, int rest = 5) {
  nlohmann::json frames = nlohmann::json::array();
  frames.push_back({{"select", {"door"}}});
  quiet(frames, 10);
  frames.push_back({{"hover", {"glass_ball"}}});
  quiet(frames, 30);
  const int at = static_cast<int>(frames.size());
  click["select"] = {"glass_ball"};
  frames.push_back(click);
  for (const auto& f : after) frames.push_back(f);
  quiet(frames, rest);
  *script_path = tmp.file("s.json");
  test::write_text(*script_path, nlohmann::json{{"frames", frames}}.dump());
  SessionRun run = run_two_process(tmp, *script_path, "tcp");
  EXPECT_EQ(run.stats["frames"].size(), frames.size());
  return {std::move(run), at};
}

TEST(Speculative, AHoveredObjectsCandidateServesTheClickExactly) {
  test::TempDir tmp;
  std::string script;
  const auto [run, click] = hover_then_click(
      tmp, nlohmann::json::object(),
      nlohmann::json::array({{{"translate", {{"object", "glass_ball"}, {"by", {0.2, 0.0, 0.1}}}}}}), &script);
  const auto& f = run.stats["frames"];
  ASSERT_GT(f.size(), static_cast<std::size_t>(click + 1));
  // The click's own frame: the split path on the candidate, no full trace, no wait.
  EXPECT_EQ(f[click]["mode"], "split") << f[click].dump();
  EXPECT_EQ(f[click].value("candidate", false), true) << f[click].dump();
  EXPECT_EQ(f[click + 1]["mode"], "split") << f[click + 1].dump();
  EXPECT_GE(run.stats["link"]["candidates_used"].get<int>(), 1) << run.stats["link"].dump();
  EXPECT_NE(run.precompute_log.find("candidates"), std::string::npos);
  expect_exact(tmp, script, run);
}

TEST(Speculative, ACandidateForAnEarlierCameraIsRefused) {
  test::TempDir tmp;
  std::string script;
  // The candidate was computed for the camera before this one: the click may not use it.
  const auto [run, click] = hover_then_click(tmp, {{"camera", {{"eye", {5.2, 2.8, 7.2}}}}},
                                             nlohmann::json::array(), &script, 15);
  const auto& f = run.stats["frames"];
  ASSERT_GT(f.size(), static_cast<std::size_t>(click));
  // It is traced or warped, or split on the node's own frame for this state where that
  // came in time (a small view precomputes in a few ms): never split on the candidate.
  EXPECT_FALSE(f[click].value("candidate", false)) << f[click].dump();
  // Candidates were made (for the hover), and the click waited for its own precompute.
  EXPECT_GE(run.stats["link"]["candidates"].get<int>(), 1) << run.stats["link"].dump();
  EXPECT_EQ(run.stats["link"]["candidates_used"], 0) << run.stats["link"].dump();
  EXPECT_EQ(f[f.size() - 1]["mode"], "split") << f.dump();
  expect_exact(tmp, script, run);
}

// --- The precompute node's order of work, seen from a raw client ---

// The next frame from the node, which must be of `state_version` and `hint_serial`.
void expect_next_frame(protocol::DealerLink& link, std::uint64_t state_version, std::uint64_t hint_serial,
                       const std::vector<ObjectId>* selection = nullptr);

// The next frame from the node; fails the test after a minute without one. It beats
// meanwhile, as an interact node does: a precompute that takes longer than the silence
// timeout (a loaded host, a sanitizer) must not make the node forget us.
std::optional<protocol::FrameMsg> next_frame(protocol::DealerLink& link) {
  protocol::Heartbeats beats;
  for (int i = 0; i < 3000; ++i) {
    if (const auto beat = beats.due(std::chrono::steady_clock::now())) link.send(protocol::encode(*beat));
    auto r = link.receive(std::chrono::milliseconds(20));
    if (!r) continue;
    auto m = protocol::decode(r->bytes, demo_limits());
    if (auto* f = std::get_if<protocol::FrameMsg>(&m)) return std::move(*f);
  }
  ADD_FAILURE() << "no frame from the precompute node";
  return std::nullopt;
}

void expect_next_frame(protocol::DealerLink& link, std::uint64_t state_version, std::uint64_t hint_serial,
                       const std::vector<ObjectId>* selection) {
  const auto f = next_frame(link);
  ASSERT_TRUE(f);
  EXPECT_EQ(f->state_version, state_version);
  EXPECT_EQ(f->hint_serial, hint_serial);
  if (selection) {
    EXPECT_EQ(f->gbuffer->state.selection, *selection);
  }
}

// A precompute node on the demo, on one thread, and a raw client's link to it.
struct RawClient {
  const std::string endpoint = "tcp://127.0.0.1:" + std::to_string(test::free_port());
  test::Background pre{{kPrecompute, "--scene", "demo", "--listen", endpoint, "--threads", "1"}};
  protocol::DealerLink link{endpoint};

  // Stops the node, which must exit cleanly.
  void stop() {
    pre.signal(SIGTERM);
    EXPECT_EQ(pre.wait(10.0), 0) << pre.err();
  }
};

// Version 1 of a state: one view of the scene's camera, every object where it is.
protocol::ViewStateMsg first_state(const SceneDesc& scene, int width, int height) {
  protocol::ViewStateMsg state;
  state.version = 1;
  state.views.push_back({0, scene.camera, width, height});
  for (const ObjectDesc& o : scene.objects) state.transforms.push_back(o.transform);
  return state;
}

TEST(Speculative, CandidatesNeverDelayARequestedState) {
  const SceneDesc scene = demo_scene();
  RawClient client;
  protocol::DealerLink& link = client.link;
  ASSERT_TRUE(handshake(link)) << client.pre.err();
  protocol::ViewStateMsg state = first_state(scene, 1280, 720);  // a precompute long enough to arrive mid-way
  state.selection = scene.resolve("door");
  protocol::HintsMsg hints{1, 1, state.transforms, {}};
  for (const char* name : {"glass_ball", "body", "window", "mirror"}) hints.candidates.push_back(scene.resolve(name));
  link.send(protocol::encode(state));
  link.send(protocol::encode(hints));
  // Credit for two frames: the state's and one candidate. The next candidate is then
  // computed but held until more credit comes, and none after it.
  link.send(protocol::encode(protocol::Credit{2}));
  expect_next_frame(link, 1, 0);
  expect_next_frame(link, 1, 1, &hints.candidates[0]);
  // A new state while candidates remain: its frame goes before the candidate held, and
  // the rest of the old state's candidates are never computed.
  state.version = 2;
  state.selection = hints.candidates[1];
  link.send(protocol::encode(state));
  link.send(protocol::encode(protocol::Credit{1}));
  expect_next_frame(link, 2, 0);
  client.stop();
  // The log's last line counts them: the state's two frames, and at most the candidate
  // sent and the one held.
  const std::string& log = client.pre.err();
  const auto at = log.find("frames computed, ");
  ASSERT_NE(at, std::string::npos) << log;
  EXPECT_NE(log.find("(2 frames computed"), std::string::npos) << log;
  EXPECT_LE(std::stoi(log.substr(at + std::string("frames computed, ").size())), 2) << log;
}

// A frame that waits for credit says when it left, not when it was ready: its sent_ns is
// never earlier than a heartbeat the node sent before it (protocol/README.md, Frame).
TEST(Speculative, AFrameHeldForCreditSaysWhenItWasSent) {
  RawClient client;
  protocol::DealerLink& link = client.link;
  ASSERT_TRUE(handshake(link)) << client.pre.err();
  link.send(protocol::encode(first_state(demo_scene(), kWidth, kHeight)));
  // No credit yet: the frame is computed and held while the node beats. The first
  // precompute is done before the node's Stats, which only a beat between its loops sends.
  std::uint64_t last_beat_ns = 0;
  int stats = 0;
  protocol::Heartbeats beats;
  for (int i = 0; i < 3000 && stats < 2; ++i) {
    if (const auto beat = beats.due(std::chrono::steady_clock::now())) link.send(protocol::encode(*beat));
    auto r = link.receive(std::chrono::milliseconds(20));
    if (!r) continue;
    const auto m = protocol::decode(r->bytes, demo_limits());
    ASSERT_FALSE(std::holds_alternative<protocol::FrameMsg>(m)) << "a frame without credit";
    if (const auto* h = std::get_if<protocol::Heartbeat>(&m)) last_beat_ns = h->sent_ns;
    if (const auto* st = std::get_if<protocol::Stats>(&m)) stats += st->precomputes >= 1;
  }
  ASSERT_EQ(stats, 2) << client.pre.err();
  ASSERT_GT(last_beat_ns, 0u);
  link.send(protocol::encode(protocol::Credit{1}));
  const auto f = next_frame(link);
  ASSERT_TRUE(f);
  EXPECT_EQ(f->state_version, 1u);
  EXPECT_GE(f->sent_ns, last_beat_ns);
  client.stop();
}

}  // namespace
}  // namespace splitray
