// The window: its controls driven without a window (picking, selection, drag math, the
// log a headless run replays), and the real window under a virtual X server, compared
// with the headless frame of the same state.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>

#include "core/camera.h"
#include "interact_node/controls.h"
#include "interact_node/input_script.h"
#include "core/error.h"
#include "core/image.h"
#include "core/scene.h"
#include "core/scene_builders.h"
#include "interact_node/script.h"
#include "interact_node/session.h"
#include "tests/test_util.h"

namespace splitray {
namespace {

constexpr int kWindowW = 160, kWindowH = 90;

ObjectId id_of(const Scene& scene, const std::string& name) {
  for (ObjectId i = 0; i < scene.object_count(); ++i)
    if (scene.object(i).name == name) return i;
  throw Error("no object " + name);
}

// Where a world point shows, as a whole pixel's position (its top-left corner).
glm::vec2 pixel_of(const Camera& camera, int w, int h, const glm::vec3& p) {
  const glm::vec3 q = CameraRays(camera, w, h).project(p);
  return glm::floor(glm::vec2(q));
}

InputEvent press(glm::vec2 pos, MouseButton b = MouseButton::Left, Modifiers m = {}) {
  InputEvent e;
  e.kind = InputEvent::Kind::Press;
  e.pos = pos;
  e.button = b;
  e.mods = m;
  return e;
}
InputEvent release(glm::vec2 pos, MouseButton b = MouseButton::Left) {
  InputEvent e = press(pos, b);
  e.kind = InputEvent::Kind::Release;
  return e;
}
InputEvent move(glm::vec2 pos) {
  InputEvent e;
  e.kind = InputEvent::Kind::Move;
  e.pos = pos;
  return e;
}
InputEvent scroll(glm::vec2 pos, float dy) {
  InputEvent e;
  e.kind = InputEvent::Kind::Scroll;
  e.pos = pos;
  e.scroll = dy;
  return e;
}
InputEvent key(char k) {
  InputEvent e;
  e.kind = InputEvent::Kind::Key;
  e.key = k;
  return e;
}

struct WindowFixture {
  Scene scene{demo_scene()};
  Session session{scene, kWindowW, kWindowH, 1, RenderMode::Split};
  Controls controls{scene, session, kWindowW, kWindowH};
  ObjectId door = id_of(scene, "door"), handle = id_of(scene, "door_handle"),
           ball = id_of(scene, "glass_ball");

  // The middle of the door's outer face, clear of the handle.
  glm::vec2 door_pixel() const {
    const Bounds b = scene.world_bounds(door);
    return pixel_of(session.camera(), kWindowW, kWindowH, {0.5f * (b.lo.x + b.hi.x), 0.6f, b.hi.z});
  }
  glm::vec2 ball_pixel() const {
    return pixel_of(session.camera(), kWindowW, kWindowH, scene.world_bounds(ball).center());
  }
  void click(glm::vec2 pos, Modifiers m = {}) {
    controls.handle(press(pos, MouseButton::Left, m));
    controls.handle(release(pos));
  }
};

std::vector<ObjectId> sorted(std::vector<ObjectId> v) {
  std::sort(v.begin(), v.end());
  return v;
}

TEST(Controls, ClickOnTheDoorSelectsDoorAndHandle) {
  WindowFixture f;
  ASSERT_EQ(f.controls.pick(f.door_pixel()), std::optional<ObjectId>(f.door));
  f.click(f.door_pixel());
  EXPECT_EQ(sorted(f.session.selection()), sorted({f.door, f.handle}));
  EXPECT_FALSE(f.controls.grabbing());
}

TEST(Controls, ShiftClickAddsAndClickOnSkyReleases) {
  WindowFixture f;
  f.click(f.door_pixel());
  ASSERT_EQ(f.controls.pick(f.ball_pixel()), std::optional<ObjectId>(f.ball));
  f.click(f.ball_pixel(), {.shift = true});
  EXPECT_EQ(sorted(f.session.selection()), sorted({f.door, f.handle, f.ball}));
  // Pressing on a selected object keeps the selection (to drag it all); a click without
  // a drag then selects that object's set alone.
  f.controls.handle(press(f.ball_pixel()));
  EXPECT_EQ(f.session.selection().size(), 3u);
  f.controls.handle(release(f.ball_pixel()));
  EXPECT_EQ(f.session.selection(), std::vector<ObjectId>{f.ball});
  f.click(f.door_pixel());
  EXPECT_EQ(sorted(f.session.selection()), sorted({f.door, f.handle}));
  const glm::vec2 sky(2, 2);
  ASSERT_FALSE(f.controls.pick(sky).has_value());
  f.click(sky);
  EXPECT_TRUE(f.session.selection().empty());
}

TEST(Controls, DragMovesTheSelectionWithTheCursor) {
  WindowFixture f;
  const glm::vec2 from = f.door_pixel(), to = from + glm::vec2(23, -9);
  const glm::mat4 door0 = f.scene.transform(f.door), handle0 = f.scene.transform(f.handle);
  // The point grabbed: the door's hit through the pixel's centre.
  const Ray ray = CameraRays(f.session.camera(), kWindowW, kWindowH).primary(int(from.x), int(from.y));
  const auto hit = intersect(f.scene.all().handle(), ray);
  ASSERT_TRUE(hit);
  const glm::vec3 grabbed = ray.org + hit->t * ray.dir;

  f.controls.handle(press(from));
  EXPECT_TRUE(f.controls.grabbing());
  for (int s = 1; s <= 5; ++s) f.controls.handle(move(glm::round(from + (to - from) * (s / 5.0f))));
  f.controls.handle(release(to));
  EXPECT_FALSE(f.controls.grabbing());

  const glm::vec3 offset = glm::vec3(f.scene.transform(f.door)[3] - door0[3]);
  EXPECT_NEAR(glm::length(offset - glm::vec3(f.scene.transform(f.handle)[3] - handle0[3])), 0.0f, 1e-5f);
  // In the view plane, and the grabbed point is under the cursor again.
  const Camera& cam = f.session.camera();
  EXPECT_NEAR(glm::dot(offset, glm::normalize(cam.target - cam.eye)), 0.0f, 1e-4f);
  const glm::vec3 seen = CameraRays(cam, kWindowW, kWindowH).project(grabbed + offset);
  EXPECT_NEAR(seen.x, to.x + 0.5f, 1e-2f);
  EXPECT_NEAR(seen.y, to.y + 0.5f, 1e-2f);
  EXPECT_GT(glm::length(offset), 0.1f);
}

TEST(Controls, WheelMovesTheSelectionAlongTheViewAxisElseDollies) {
  WindowFixture f;
  f.click(f.door_pixel());
  const Camera cam = f.session.camera();
  const glm::vec3 forward = glm::normalize(cam.target - cam.eye);
  const glm::mat4 door0 = f.scene.transform(f.door);
  f.controls.handle(scroll(f.door_pixel(), 1.0f));
  const glm::vec3 offset = glm::vec3(f.scene.transform(f.door)[3] - door0[3]);
  EXPECT_GT(glm::dot(offset, forward), 0.0f);  // wheel up: away from the camera
  EXPECT_NEAR(glm::length(glm::cross(offset, forward)), 0.0f, 1e-5f);
  EXPECT_EQ(f.session.camera(), cam);

  // On the sky: the camera dollies toward its target; nothing moves.
  const glm::mat4 door1 = f.scene.transform(f.door);
  f.controls.handle(scroll({2, 2}, 1.0f));
  EXPECT_EQ(f.scene.transform(f.door), door1);
  EXPECT_EQ(f.session.camera().target, cam.target);
  EXPECT_LT(glm::length(f.session.camera().eye - cam.target), glm::length(cam.eye - cam.target));
  EXPECT_NEAR(glm::dot(glm::normalize(f.session.camera().target - f.session.camera().eye), forward), 1.0f,
              1e-5f);
}

TEST(Controls, RightDragRotatesAboutTheBoundsCentre) {
  WindowFixture f;
  f.click(f.ball_pixel());
  const glm::vec3 centre = f.scene.world_bounds(f.ball).center();
  const glm::mat4 before = f.scene.transform(f.ball);
  f.controls.handle(press(f.ball_pixel(), MouseButton::Right));
  f.controls.handle(move(f.ball_pixel() + glm::vec2(30, 12)));
  f.controls.handle(release(f.ball_pixel(), MouseButton::Right));
  const glm::mat4 delta = f.scene.transform(f.ball) * glm::inverse(before);
  EXPECT_NEAR(glm::length(glm::vec3(delta * glm::vec4(centre, 1.0f)) - centre), 0.0f, 1e-4f);
  EXPECT_GT(glm::length(glm::vec3(delta[0]) - glm::vec3(1, 0, 0)), 0.1f);  // it did turn
}

TEST(Controls, OrbitAndFlyMoveTheCameraOnly) {
  WindowFixture f;
  const Camera cam = f.session.camera();
  const glm::mat4 door0 = f.scene.transform(f.door);
  f.controls.handle(press({2, 2}, MouseButton::Middle));
  f.controls.handle(move({40, 10}));
  f.controls.handle(release({40, 10}, MouseButton::Middle));
  EXPECT_EQ(f.session.camera().target, cam.target);
  EXPECT_NEAR(glm::length(f.session.camera().eye - cam.target), glm::length(cam.eye - cam.target), 1e-4f);
  EXPECT_GT(glm::length(f.session.camera().eye - cam.eye), 0.1f);
  EXPECT_EQ(f.scene.transform(f.door), door0);

  const Camera c1 = f.session.camera();
  EXPECT_EQ(f.controls.handle(key('w')), WindowAction::None);
  const glm::vec3 moved = f.session.camera().eye - c1.eye;
  EXPECT_GT(glm::dot(moved, c1.target - c1.eye), 0.0f);
  EXPECT_NEAR(glm::length(f.session.camera().target - c1.target - moved), 0.0f, 1e-5f);
}

TEST(Controls, KeysAskTheWindowToSaveHelpOrQuit) {
  WindowFixture f;
  EXPECT_EQ(f.controls.handle(key('p')), WindowAction::SaveFrame);
  EXPECT_EQ(f.controls.handle(key('g')), WindowAction::SaveGBuffer);
  EXPECT_EQ(f.controls.handle(key('h')), WindowAction::ShowHelp);
  EXPECT_EQ(f.controls.handle(key(kEscape)), WindowAction::Quit);
  EXPECT_EQ(f.controls.handle(key('z')), WindowAction::None);
}

TEST(Controls, TheLogReplaysToTheSameStateExactly) {
  WindowFixture f;
  f.click(f.door_pixel());
  f.controls.handle(press(f.door_pixel()));
  f.controls.handle(move(f.door_pixel() + glm::vec2(7, 3)));
  f.controls.handle(scroll(f.door_pixel() + glm::vec2(7, 3), -1.0f));
  f.controls.handle(release(f.door_pixel()));
  f.controls.handle(press(f.ball_pixel(), MouseButton::Left, {.shift = true}));
  f.controls.handle(move(f.ball_pixel() + glm::vec2(5, 9)));
  f.controls.handle(release(f.ball_pixel()));
  f.controls.handle(press(f.ball_pixel(), MouseButton::Left, {.ctrl = true}));
  f.controls.handle(move(f.ball_pixel() + glm::vec2(-11, 4)));
  f.controls.handle(release(f.ball_pixel()));
  f.controls.handle(key('d'));
  f.controls.handle(press({3, 3}, MouseButton::Left, {.alt = true}));
  f.controls.handle(move({9, 1}));
  f.controls.handle(release({9, 1}));

  Scene replay_scene(demo_scene());
  Session replay(replay_scene, kWindowW, kWindowH, 1, RenderMode::Split);
  for (const ScriptFrame& frame :
       parse_script(f.controls.log_json(), "log", replay_scene.desc(), replay.camera()))
    replay.apply(frame);
  EXPECT_EQ(replay.camera(), f.session.camera());
  EXPECT_EQ(replay.selection(), f.session.selection());
  for (ObjectId i = 0; i < f.scene.object_count(); ++i)
    EXPECT_EQ(replay_scene.transform(i), f.scene.transform(i)) << f.scene.object(i).name;
}

TEST(Controls, SelectionMaskIsTheSelectionsPrimaryHits) {
  WindowFixture f;
  const auto none = f.controls.selection_mask();
  EXPECT_EQ(std::count(none.begin(), none.end(), 1), 0);
  f.click(f.door_pixel());
  const auto mask = f.controls.selection_mask();
  int n = 0;
  for (int y = 0; y < kWindowH; ++y)
    for (int x = 0; x < kWindowW; ++x) {
      const auto id = f.controls.pick({x, y});
      const bool want = id && (*id == f.door || *id == f.handle);
      EXPECT_EQ(mask[y * kWindowW + x] != 0, want) << x << "," << y;
      n += want;
    }
  EXPECT_GT(n, 10);
}

TEST(Controls, InputScriptsExpandToEvents) {
  const auto events = parse_input_script(
      R"({"events": [{"click": [10, 20], "shift": true}, {"drag": {"from": [0, 0], "to": [8, 4], "steps": 2}},
                     {"scroll": {"at": [1, 2], "dy": -1}}, {"key": "P"}, {"key": "escape"}, {"wait": 2}]})",
      "s.json");
  ASSERT_EQ(events.size(), 3u + 5u + 1u + 2u + 2u);
  EXPECT_EQ(events[1]->kind, InputEvent::Kind::Press);
  EXPECT_TRUE(events[1]->mods.shift);
  EXPECT_EQ(events[1]->pos, glm::vec2(10, 20));
  EXPECT_EQ(events[5]->pos, glm::vec2(4, 2));
  EXPECT_EQ(events[7]->kind, InputEvent::Kind::Release);
  EXPECT_EQ(events[8]->scroll, -1.0f);
  EXPECT_EQ(events[9]->key, 'p');
  EXPECT_EQ(events[10]->key, kEscape);
  EXPECT_FALSE(events[11].has_value());
  for (const char* bad : {"[]", R"({"events": [{"jump": 1}]})", R"({"events": [{"click": [1]}]})",
                          R"({"events": [{"key": "F1"}]})"}) {
    try {
      parse_input_script(bad, "bad.json");
      ADD_FAILURE() << bad;
    } catch (const Error& e) {
      EXPECT_EQ(std::string(e.what()).rfind("bad.json", 0), 0u) << e.what();
    }
  }
}

// The real window, under a virtual X server.

test::ProcessResult in_window(const std::vector<std::string>& args) {
  // The GL driver leaves allocations behind and is unloaded before LeakSanitizer looks,
  // so they cannot be suppressed by name: leaks are not checked in the windowed process
  // (the headless replay still is, under the sanitizer presets).
  std::vector<std::string> argv = {test::xvfb_run(),        "-a",           "-s",
                                   "-screen 0 1024x768x24", "/usr/bin/env", "LSAN_OPTIONS=detect_leaks=0",
                                   SPLITRAY_INTERACT_NODE};
  argv.insert(argv.end(), args.begin(), args.end());
  return test::run_process(argv, {"DISPLAY", "WAYLAND_DISPLAY"}, 60.0);
}

int max_channel_diff(const Image8& a, const Image8& b) {
  int d = 0;
  for (std::size_t i = 0; i < a.rgb.size(); ++i) d = std::max(d, std::abs(int(a.rgb[i]) - int(b.rgb[i])));
  return d;
}

TEST(Window, ADragShowsWhatHeadlessRendersForTheSameState) {
  if (test::xvfb_run().empty()) GTEST_SKIP() << "no xvfb-run";
  constexpr int w = 320, h = 180;
  test::TempDir dir;
  Scene scene(demo_scene());
  const Bounds door = scene.world_bounds(id_of(scene, "door"));
  const glm::vec2 at = pixel_of(scene.camera(), w, h, {0.5f * (door.lo.x + door.hi.x), 0.6f, door.hi.z});
  char events[512];
  std::snprintf(events, sizeof events,
                R"({"events": [{"click": [%d, %d]}, {"drag": {"from": [%d, %d], "to": [%d, %d], "steps": 4}},
                               {"wait": 1}, {"key": "p"}]})",
                int(at.x), int(at.y), int(at.x), int(at.y), int(at.x) + 30, int(at.y) - 8);
  test::write_text(dir.file("in.json"), events);
  const std::string size = std::to_string(w) + "x" + std::to_string(h);
  auto r = in_window({"--size", size, "--input-script", dir.file("in.json"), "--auto-exit-after-frames", "2",
                      "--no-overlay", "--max-spp", "1", "--window-dump", dir.file("window.png"), "--state-out",
                      dir.file("state.json"), "--out", dir.file("saved")});
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  const Image8 shown = read_png(dir.file("window.png"));
  ASSERT_EQ(shown.width, w);
  ASSERT_EQ(shown.height, h);

  // The state the window ended in, replayed headless: the same frame.
  const auto frames =
      parse_script(test::read_text(dir.file("state.json")), "state", scene.desc(), scene.camera());
  ASSERT_GT(frames.size(), 2u);
  ASSERT_TRUE(frames.front().select);
  EXPECT_EQ(frames.front().select->size(), 2u);  // door and handle
  r = test::run_process({SPLITRAY_INTERACT_NODE, "--headless", "--size", size, "--script",
                         dir.file("state.json"), "--out", dir.file("headless"), "--max-spp", "1"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  char last[32];
  std::snprintf(last, sizeof last, "frame_%04d.exr", int(frames.size()) - 1);
  const Image8 want = to_srgb8(read_exr(dir.file("headless") + "/" + last));
  EXPECT_LE(max_channel_diff(shown, want), 1);  // exact with Mesa: texels drawn 1:1, nearest
  // The door did move: the first frame differs.
  const Image8 first = to_srgb8(read_exr(dir.file("headless") + "/frame_0000.exr"));
  EXPECT_GT(max_channel_diff(shown, first), 16);
  // `p` saved the frame the window showed.
  EXPECT_LE(max_channel_diff(read_png(dir.file("saved") + "/frame_0000.png"), want), 1);
  EXPECT_TRUE(std::filesystem::exists(dir.file("saved") + "/frame_0000.exr"));

  // With the overlay, larger so that the text leaves the door clear: the selection is
  // outlined, and `p` still saves the image without it.
  const int w2 = 640, h2 = 360;
  const glm::vec2 at2 = pixel_of(scene.camera(), w2, h2, {0.5f * (door.lo.x + door.hi.x), 0.6f, door.hi.z});
  std::snprintf(events, sizeof events, R"({"events": [{"click": [%d, %d]}, {"wait": 1}, {"key": "p"}]})",
                int(at2.x), int(at2.y));
  test::write_text(dir.file("in2.json"), events);
  r = in_window({"--size", std::to_string(w2) + "x" + std::to_string(h2), "--input-script",
                 dir.file("in2.json"), "--auto-exit-after-frames", "1", "--max-spp", "1", "--window-dump",
                 dir.file("overlay.png"), "--out", dir.file("saved2")});
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  const Image8 overlay = read_png(dir.file("overlay.png"));
  const Image8 plain = read_png(dir.file("saved2") + "/frame_0000.png");
  ASSERT_EQ(overlay.rgb.size(), plain.rgb.size());
  int outline = 0;
  for (std::size_t i = 0; i < overlay.rgb.size(); i += 3)
    outline += overlay.rgb[i] == 255 && overlay.rgb[i + 1] == 150 && overlay.rgb[i + 2] == 20;
  EXPECT_GT(outline, 50);
  // Away from the text (top left) and the door, the window shows the saved image itself.
  int far_diff = 0;
  for (int y = h2 / 2; y < h2; ++y)
    for (int x = 0; x < w2 / 4; ++x)
      for (int c = 0; c < 3; ++c) {
        const std::size_t i = (static_cast<std::size_t>(y) * w2 + x) * 3 + c;
        far_diff = std::max(far_diff, std::abs(int(overlay.rgb[i]) - int(plain.rgb[i])));
      }
  EXPECT_LE(far_diff, 1);
}

TEST(Window, AtRestRefinesToTheStillOfAsManySamples) {
  if (test::xvfb_run().empty()) GTEST_SKIP() << "no xvfb-run";
  test::TempDir dir;
  // Nothing happens: after the first frame, each frame adds a sample pass, up to 4.
  test::write_text(dir.file("in.json"), R"({"events": [{"wait": 1}]})");
  const auto r = in_window({"--size", "96x54", "--input-script", dir.file("in.json"), "--auto-exit-after-frames", "6",
                            "--max-spp", "4", "--no-overlay", "--window-dump", dir.file("window.png")});
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  const auto still = test::run_process(
      {SPLITRAY_INTERACT_NODE, "--headless", "--size", "96x54", "--spp", "4", "--out", dir.file("still.png")});
  ASSERT_EQ(still.exit_code, 0) << still.err;
  const auto one = test::run_process(
      {SPLITRAY_INTERACT_NODE, "--headless", "--size", "96x54", "--spp", "1", "--out", dir.file("one.png")});
  ASSERT_EQ(one.exit_code, 0) << one.err;
  const Image8 shown = read_png(dir.file("window.png"));
  EXPECT_LE(max_channel_diff(shown, read_png(dir.file("still.png"))), 1);
  EXPECT_GT(max_channel_diff(shown, read_png(dir.file("one.png"))), 10);  // it did refine
}

}  // namespace
}  // namespace splitray
