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

}  // namespace
}  // namespace splitray
