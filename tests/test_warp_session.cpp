// Warped frames as the user sees them: the session's warp rule over an orbit in the
// mirror scene, and a camera jump while a precompute node behind a slow link cannot
// keep up. Every warped frame is measured against the full trace of the same state.
#include <signal.h>

#include <cstdio>

#include <glm/gtc/matrix_transform.hpp>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/scene_builders.h"
#include "interact_node/session.h"
#include "tests/test_util.h"
#include "core/warp.h"

namespace splitray {
namespace {

constexpr double kMinWarpDb = 30.0;  // the floor for a presented warped frame

TEST(WarpSession, AnOrbitInTheMirrorSceneKeepsEveryWarpedFrameAbove30dB) {
  Scene scene(mirrors_scene());
  const int w = 240, h = 135;
  Session session(scene, w, h, 1, RenderMode::Split);
  session.set_frames_per_precompute(16);  // the source grows up to 16 frames old
  session.select(scene.desc().resolve("probe"));
  const Camera c0 = scene.camera();
  int warped = 0;
  for (int f = 0; f < 24; ++f) {
    // The eye 0.5 degrees a frame about the vertical through the target.
    Camera c = c0;
    const glm::mat4 r = glm::rotate(glm::mat4(1.0f), glm::radians(0.5f * static_cast<float>(f)), c0.up);
    c.eye = c0.target + glm::vec3(r * glm::vec4(c0.eye - c0.target, 0.0f));
    session.set_camera(c);
    const FrameStats s = session.render();
    if (s.mode != RenderMode::Warped) continue;
    ++warped;
    scene.set_eye(c.eye);
    const double db = psnr(session.image(), Tracer(scene, 1).render(c, w, h));
    EXPECT_GE(db, kMinWarpDb) << "frame " << f << ", source " << s.frames_since_precompute << " frames old";
    EXPECT_GT(s.warp.reshaded, 0u);  // the mirrors are shaded for the current camera
  }
  EXPECT_GE(warped, 12);  // most of the orbit is warped: the warp keeps its use
}

using test::frame_file;
using test::kInteract;
using test::kPrecompute;
using test::kProxy;

// The case: the camera jumps to another eye, target and field of view while the
// precompute node, behind a 150 ms link, is slower than the script. The frame at the
// jump is a full trace (saying why it was not warped) or a warp of at least 30 dB.
TEST(WarpSession, ACameraJumpBehindASlowPrecomputeNodeIsNeverABrokenPicture) {
  test::TempDir tmp;
  nlohmann::json frames = nlohmann::json::array();
  auto pause = [&](int n) {
    for (int i = 0; i < n; ++i) frames.push_back(nlohmann::json::object());
  };
  frames.push_back({{"select", {"door"}}});
  pause(50);  // the node's frames arrive, 150 ms late each way
  const int jump = static_cast<int>(frames.size());
  frames.push_back({{"camera", {{"eye", {5.2, 2.8, 7.2}}, {"target", {0.2, 0.6, 0.0}}, {"fov_deg", 50.0}}}});
  pause(40);
  // Then small turns, a frame each: warped while the node's frame for them travels.
  for (int i = 1; i <= 10; ++i) frames.push_back({{"camera", {{"target", {0.2 + 0.01 * i, 0.6, 0.0}}}}});
  const std::string script = tmp.file("s.json"), out = tmp.file("o"), full = tmp.file("full");
  test::write_text(script, nlohmann::json{{"frames", frames}}.dump());
  const std::string size = "160x90";
  const int pre_port = test::free_port(), proxy_port = test::free_port();
  test::Background pre({kPrecompute, "--scene", "demo", "--listen", "tcp://127.0.0.1:" + std::to_string(pre_port),
                        "--threads", "1"});
  test::Background proxy({kProxy, "--listen", std::to_string(proxy_port), "--to", std::to_string(pre_port),
                          "--delay-ms", "150", "--max-seconds", "120"});
  const auto r = test::run_process({kInteract, "--headless", "--size", size, "--script", script, "--out", out,
                                    "--connect", "tcp://127.0.0.1:" + std::to_string(proxy_port), "--min-frame-ms",
                                    "40", "--max-spp", "1"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  pre.signal(SIGTERM);
  EXPECT_EQ(pre.wait(10.0), 0) << pre.err();
  const auto ref = test::run_process({kInteract, "--headless", "--size", size, "--script", script, "--out", full,
                                      "--mode", "full", "--max-spp", "1"});
  ASSERT_EQ(ref.exit_code, 0) << ref.err;
  const auto stats = nlohmann::json::parse(test::read_text(out + "/stats.json"))["frames"];
  ASSERT_EQ(static_cast<int>(stats.size()), static_cast<int>(frames.size()));
  int from_node = 0;
  for (const auto& f : stats) from_node += f["source"] == "tcp" && f["mode"] == "split";
  EXPECT_GT(from_node, 3);  // the link worked: there were exact frames to warp from
  for (int i = 0; i < static_cast<int>(stats.size()); ++i) {
    const double db = psnr(read_exr(frame_file(out, i)), read_exr(frame_file(full, i)));
    SCOPED_TRACE("frame " + std::to_string(i) + ": " + stats[i].dump());
    if (stats[i]["mode"] == "warped") {
      EXPECT_GE(db, kMinWarpDb);
      EXPECT_TRUE(stats[i].contains("warp_why") && stats[i].contains("warp_source"));
    } else if (i == jump) {
      EXPECT_EQ(stats[i]["mode"], "full");
      EXPECT_TRUE(stats[i].contains("warp_refused"));  // and says why
    }
  }
}

// With a frame budget, a camera jump past the warp rule is not a full trace's hitch: a
// reduced-resolution trace within the budget, then, while the camera holds, its tiles at
// the full resolution until it is the full trace, bit for bit.
TEST(WarpSession, ARefusedWarpShowsAReducedTraceThenRefinesItToTheFullTrace) {
  Scene scene(demo_scene());
  const int w = 160, h = 90;
  Session session(scene, w, h, 2, RenderMode::Split);
  ASSERT_TRUE(session.render().exact);  // no budget yet: the exact frame to warp from
  session.set_frame_budget(1.0);        // far less than a trace of the frame takes here
  Camera c = scene.camera();
  const glm::mat4 r = glm::rotate(glm::mat4(1.0f), glm::radians(30.0f), c.up);
  c.target = c.eye + glm::vec3(r * glm::vec4(c.target - c.eye, 0.0f));
  session.set_camera(c);
  FrameStats s = session.render();
  EXPECT_EQ(s.mode, RenderMode::Coarse);
  EXPECT_EQ(s.warp_refused, "camera turned too far");
  EXPECT_GT(s.coarse_scale, 1);
  EXPECT_FALSE(s.exact);
  std::size_t left = s.coarse_tiles_left;
  int refined = 0;
  while (!s.exact) {
    s = session.render();
    ++refined;
    if (s.exact) break;
    ASSERT_EQ(s.mode, RenderMode::Coarse);
    EXPECT_LT(s.coarse_tiles_left, left);  // each frame sharper
    left = s.coarse_tiles_left;
  }
  EXPECT_GT(refined, 1);
  EXPECT_EQ(s.mode, RenderMode::Full);
  scene.set_eye(c.eye);
  EXPECT_EQ(max_abs_diff(session.image(), Tracer(scene, 2).render(c, w, h)), 0.0f);
}

// The warp-or-reduced-trace rule in a session (frame_budget.h; its cases are
// FrameBudget.AWarpOrAReducedTraceWhicheverMeasuredNearer): in a small view a reduced
// trace's blocks span degrees, so even the mirror scene's warps, which leave most of their
// change as it was with a budget that leaves no rays, are kept.
TEST(WarpSession, InASmallViewAWarpIsNearerThanAReducedTrace) {
  Scene scene(mirrors_scene());
  const int w = 160, h = 90;
  Session session(scene, w, h, 2, RenderMode::Split);
  ASSERT_TRUE(session.render().exact);  // no budget yet: the exact frame to warp from
  session.set_frame_budget(1.0);        // no rays left after a warp's passes
  const Camera c0 = scene.camera();
  for (const float deg : {1.0f, 3.0f, 6.0f}) {
    Camera c = c0;
    const glm::mat4 r = glm::rotate(glm::mat4(1.0f), glm::radians(deg), c0.up);
    c.eye = c0.target + glm::vec3(r * glm::vec4(c0.eye - c0.target, 0.0f));
    session.set_camera(c);
    const FrameStats s = session.render();
    EXPECT_EQ(s.mode, RenderMode::Warped) << deg << " degrees: " << s.warp_refused;
    EXPECT_GT(s.warp.reshade_left, 0u) << deg << " degrees";
  }
}

// Over a precompute node while the camera orbits in real time: the camera asked for runs
// ahead of the camera shown (where it will be when its G-buffer arrives), and the frames
// are warped from those G-buffers: a warp's source is a camera that was asked for.
TEST(WarpSession, APredictedSourceIsAskedForAndUsed) {
  test::TempDir tmp;
  const SceneDesc desc = demo_scene();
  const Camera c0 = desc.camera;
  nlohmann::json frames = nlohmann::json::array();
  frames.push_back({{"t_ms", 0}});
  for (int i = 0; i <= 30; ++i) {
    // 60 degrees a second about the target's vertical, from 0.6 s to 2.1 s.
    const glm::mat4 r = glm::rotate(glm::mat4(1.0f), glm::radians(3.0f * static_cast<float>(i)), c0.up);
    const glm::vec3 eye = c0.target + glm::vec3(r * glm::vec4(c0.eye - c0.target, 0.0f));
    frames.push_back({{"t_ms", 600 + 50 * i}, {"camera", {{"eye", {eye.x, eye.y, eye.z}}}}});
  }
  frames.push_back({{"t_ms", 2600}});
  test::write_text(tmp.file("s.json"), nlohmann::json{{"frames", frames}}.dump());
  const std::string endpoint = "tcp://127.0.0.1:" + std::to_string(test::free_port());
  test::Background pre(test::precompute_args(endpoint));
  const std::string out = tmp.file("o");
  const auto r = test::run_interact({"--headless", "--size", "160x90", "--depth", "2", "--script", tmp.file("s.json"),
                                     "--out", out, "--realtime", "--stats-only", "--max-spp", "1", "--connect", endpoint});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  pre.signal(SIGTERM);
  EXPECT_EQ(pre.wait(10.0), 0) << pre.err();
  const auto stats = test::stats_of(out)["frames"];
  std::vector<glm::vec3> asked;
  int ahead = 0, from_asked = 0, exact_after = 0;
  auto vec = [](const nlohmann::json& j) { return glm::vec3(j[0].get<float>(), j[1].get<float>(), j[2].get<float>()); };
  for (const auto& f : stats) {
    SCOPED_TRACE(f.dump());
    const double t = f["t_ms"].get<double>();
    if (f.contains("asked")) {
      asked.push_back(vec(f["asked"]["eye"]));
      ahead += glm::length(asked.back() - vec(f["camera"]["eye"])) > 1e-3f && f["ask_ahead_ms"].get<double>() > 0.0;
    }
    if (f["mode"] == "warped" && t > 600.0)
      for (const glm::vec3& a : asked) from_asked += glm::length(a - vec(f["warp_source"]["eye"])) < 1e-4f ? 1 : 0;
    exact_after += t > 2100.0 && f["exact"].get<bool>();
  }
  EXPECT_GT(ahead, 5);       // asked ahead while it moved
  EXPECT_GT(from_asked, 0);  // and warped from what it asked for
  EXPECT_GT(exact_after, 0); // once it stopped, the exact frame
}

}  // namespace
}  // namespace splitray
