// Timed scripts: the state between two timed frames (the camera along its path, moves
// spread over the time), and a script played in real time, each frame shown rendered for
// its own start time, its exact frames the full trace.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "core/camera_motion.h"
#include "core/precompute.h"
#include "core/image.h"
#include "core/scene_builders.h"
#include "interact_node/session.h"
#include "interact_node/timeline.h"
#include "tests/test_util.h"

namespace splitray {
namespace {

glm::vec3 vec_of(const nlohmann::json& j) { return {j[0].get<float>(), j[1].get<float>(), j[2].get<float>()}; }

TEST(Timeline, TheStateBetweenTimedFramesIsOnTheirPath) {
  Scene scene(demo_scene());
  Session session(scene, 64, 36, 1, RenderMode::Split);
  Timeline timeline(session, 10.0);
  const Camera c0 = session.camera();
  const std::vector<ObjectId> door = scene.desc().resolve("door");
  const glm::mat4 door0 = scene.transform(door.front());
  Camera c1 = c0;
  c1.eye += glm::vec3(1.0f, 0.5f, -0.5f);
  ScriptFrame f;
  f.t_ms = 100.0;
  f.camera = c1;
  f.translate = ScriptFrame::Translate{door, {0.4f, 0.0f, 0.0f}};
  f.select = door;
  timeline.next(f);
  EXPECT_EQ(timeline.until_ms(), 100.0);
  timeline.advance(25.0);
  EXPECT_LE(glm::length(session.camera().eye - camera_along(c0, c1, 0.25).eye), 1e-5f);
  EXPECT_LE(glm::length(glm::vec3(scene.transform(door.front())[3] - door0[3]) - glm::vec3(0.1f, 0.0f, 0.0f)), 1e-5f);
  EXPECT_TRUE(session.selection().empty());  // a selection happens at its frame's time
  timeline.advance(75.0);
  EXPECT_LE(glm::length(glm::vec3(scene.transform(door.front())[3] - door0[3]) - glm::vec3(0.3f, 0.0f, 0.0f)), 1e-5f);
  timeline.arrive();
  EXPECT_EQ(session.camera(), c1);
  EXPECT_LE(glm::length(glm::vec3(scene.transform(door.front())[3] - door0[3]) - glm::vec3(0.4f, 0.0f, 0.0f)), 1e-5f);
  EXPECT_EQ(session.selection(), normalise_selection(scene, door));
  // A frame without a time comes one step after the one before; a rotation's pieces turn
  // about one pivot, together the whole rotation.
  ScriptFrame g;
  g.rotate = ScriptFrame::Rotate{door, {0.0f, 1.0f, 0.0f}, 30.0f, glm::vec3(0.7f, 0.4f, 0.9f)};
  const glm::mat4 before = scene.transform(door.front());
  timeline.next(g);
  EXPECT_EQ(timeline.until_ms(), 110.0);
  for (double t : {102.0, 105.0, 109.0}) timeline.advance(t);
  timeline.arrive();
  Scene whole(demo_scene());
  whole.set_transform(door.front(), before);
  Session reference(whole, 64, 36, 1, RenderMode::Split);
  reference.rotate(door, {0.0f, 1.0f, 0.0f}, 30.0f, glm::vec3(0.7f, 0.4f, 0.9f));
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r) EXPECT_NEAR(scene.transform(door.front())[c][r], whole.transform(door.front())[c][r], 1e-5f);
}

// Played in real time at 30 Hz: each frame shown has the camera of its own start time on
// the dolly's line, says what the budget chose, and is measured where it is not exact;
// the frames called exact are the full trace of their camera.
TEST(Timeline, InRealTimeEachFrameIsTheStateAtItsStartAndExactFramesAreExact) {
  test::TempDir tmp;
  const SceneDesc desc = demo_scene();
  const Camera c0 = desc.camera;
  Camera c1 = c0;
  const glm::vec3 step = 0.6f * glm::normalize(c0.target - c0.eye);
  c1.eye += step;
  c1.target += step;
  auto cam = [](const Camera& c) {
    return nlohmann::json{{"eye", {c.eye.x, c.eye.y, c.eye.z}}, {"target", {c.target.x, c.target.y, c.target.z}}};
  };
  const nlohmann::json script = {{"frames",
                                  {{{"t_ms", 0}, {"camera", cam(c0)}},
                                   {{"t_ms", 500}, {"camera", cam(c1)}},
                                   {{"t_ms", 1100}}}}};
  test::write_text(tmp.file("s.json"), script.dump());
  const std::string out = tmp.file("o");
  const auto r = test::run_interact({"--headless", "--size", "96x54", "--depth", "2", "--script", tmp.file("s.json"),
                                     "--out", out, "--realtime", "--measure-error", "--max-spp", "1"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json stats = test::stats_of(out);
  EXPECT_TRUE(stats["realtime"].get<bool>());
  const auto& frames = stats["frames"];
  ASSERT_GE(frames.size(), 10u);  // about 33 in 1.1 s at 30 Hz, whatever this host manages
  Scene scene{SceneDesc(desc)};
  const Tracer full(scene, 2);
  int exact = 0, measured = 0;
  double last_t = -1.0;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const auto& f = frames[i];
    SCOPED_TRACE("frame " + std::to_string(i) + ": " + f.dump());
    const double t = f["t_ms"].get<double>();
    EXPECT_GT(t, last_t);
    last_t = t;
    const Camera want = t < 500.0 ? camera_along(c0, c1, t / 500.0) : c1;
    EXPECT_LE(glm::length(vec_of(f["camera"]["eye"]) - want.eye), 1e-4f);
    EXPECT_TRUE(f.contains("chosen") && f.contains("budget_ms"));
    if (!f["exact"].get<bool>()) {
      EXPECT_TRUE(f.contains("predicted_ms"));  // what the budget planned
    }
    if (f["exact"].get<bool>()) {
      ++exact;
      Camera c = c0;
      c.eye = vec_of(f["camera"]["eye"]);
      c.target = vec_of(f["camera"]["target"]);
      c.up = vec_of(f["camera"]["up"]);
      c.fov_deg = f["camera"]["fov_deg"].get<float>();
      scene.set_eye(c.eye);
      EXPECT_LE(max_abs_diff(read_exr(test::frame_file(out, static_cast<int>(i))), full.render(c, 96, 54)),
                test::kTolerance);
    } else {
      ++measured;
      EXPECT_TRUE(f["psnr_db"].is_number() || f["psnr_db"].is_null());
    }
  }
  EXPECT_GT(exact, 0);  // the rest after the move: exact once its precompute is done
  EXPECT_EQ(stats["error"]["frames_exact"].get<int>(), exact);
  EXPECT_LE(stats["error"]["frames_measured"].get<int>(), measured);
  EXPECT_GT(stats["rate_hz"].get<double>(), 0.0);
}

TEST(Timeline, BadTimesAreRefusedBeforeAnyWork) {
  test::TempDir tmp;
  test::write_text(tmp.file("s.json"), R"({"frames": [{"t_ms": 100}, {"t_ms": 50}]})");
  auto r = test::run_interact({"--headless", "--size", "32x18", "--script", tmp.file("s.json"), "--out", tmp.file("o"),
                               "--realtime"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("frame 1: 't_ms' goes back in time"), std::string::npos) << r.err;
  EXPECT_TRUE(test::one_line(r.err)) << r.err;
  test::write_text(tmp.file("s.json"), R"({"frames": [{"t_ms": -1}]})");
  r = test::run_interact({"--headless", "--size", "32x18", "--script", tmp.file("s.json"), "--out", tmp.file("o")});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("'t_ms' must be a finite time of at least 0"), std::string::npos) << r.err;
  r = test::run_interact({"--headless", "--size", "32x18", "--out", tmp.file("x.png"), "--realtime"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("--realtime and --measure-error are for a --script"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace splitray
