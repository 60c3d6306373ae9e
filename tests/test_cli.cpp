// interact_node as a user runs it: a real process, its exit code, its output files.
#include <algorithm>
#include <cctype>
#include <cstdio>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/image.h"
#include "interact_node/options.h"
#include "core/scene.h"
#include "core/scene_builders.h"
#include "tests/test_util.h"
#include "core/tracer.h"

namespace splitray {
namespace {

using test::one_line;

TEST(Cli, HelpListsTheOptions) {
  const auto r = test::run_interact({"--help"});
  EXPECT_EQ(r.exit_code, 0);
  for (const char* opt : {"--scene", "--headless", "--size", "--depth", "--out", "--list-objects"})
    EXPECT_NE(r.out.find(opt), std::string::npos) << opt;
}

TEST(Cli, HelpShowsDefaultsAndRangesFromTheirConstants) {
  const auto r = test::run_interact({"--help"});
  ASSERT_EQ(r.exit_code, 0);
  // The help as one line of words: it is wrapped at 90 columns.
  std::string words;
  for (std::size_t i = 0; i < r.out.size(); ++i)
    if (!std::isspace(static_cast<unsigned char>(r.out[i])) || (!words.empty() && words.back() != ' '))
      words += std::isspace(static_cast<unsigned char>(r.out[i])) ? ' ' : r.out[i];
  EXPECT_NE(words.find("(0.." + std::to_string(kMaxDepth) + ") (default: " + std::to_string(kDefaultDepth) + ")"),
            std::string::npos)
      << r.out;
  EXPECT_NE(words.find("(default: 1280x720)"), std::string::npos);
  EXPECT_NE(words.find("window controls:"), std::string::npos);
}

TEST(Cli, OptionsTakeEqualsAndTyposGetTheNearestName) {
  test::TempDir dir;
  EXPECT_EQ(
      test::run_interact({"--headless", "--size=24x12", "--depth=1", "--spp=1", "--out", dir.file("f.png")})
          .exit_code,
      0);
  EXPECT_EQ(read_png(dir.file("f.png")).width, 24);
  const auto typo = test::run_interact({"--headles", "--out", dir.file("f.png")});
  EXPECT_EQ(typo.exit_code, 1);
  EXPECT_TRUE(one_line(typo.err)) << typo.err;
  EXPECT_NE(typo.err.find("unknown option '--headles'; did you mean --headless?"), std::string::npos) << typo.err;
  for (const std::vector<std::string>& bad :
       {std::vector<std::string>{"--depth", "17"}, {"--size", "0x9"}, {"--mode", "fast"}, {"--spp"}}) {
    const auto r = test::run_interact(bad);
    EXPECT_EQ(r.exit_code, 1) << bad[0];
    EXPECT_TRUE(one_line(r.err)) << r.err;
    EXPECT_NE(r.err.find(bad[0]), std::string::npos) << r.err;
  }
}

TEST(Cli, CombinationsThatDoNothingAreRefused) {
  test::TempDir dir;
  const std::vector<std::pair<std::vector<std::string>, std::string>> cases = {
      {{"--headless", "--out", dir.file("f.png"), "--input-script", dir.file("i.json")}, "--input-script is for the window"},
      {{"--headless", "--out", dir.file("f.png"), "--no-overlay"}, "--no-overlay is for the window"},
      {{"--headless", "--out", dir.file("f.png"), "--until-version", "3"}, "--until-version needs --subscribe"},
      {{"--headless", "--out", dir.file("f.png"), "--shm", "/x"}, "--shm needs --connect"},
      {{"--headless", "--out", dir.file("f.png"), "--connect", "tcp://127.0.0.1:9,tcp://127.0.0.1:9"},
       "--connect names tcp://127.0.0.1:9 twice"},
      {{"--headless"}, "--headless needs --out"},
      {{"--headless", "--out", dir.file("o"), "--wall", dir.file("w.json"), "--subscribe", "tcp://127.0.0.1:9",
        "--view", "front", "--max-spp", "4"},
       "--max-spp is for a single view"},
  };
  for (const auto& [args, want] : cases) {
    const auto r = test::run_interact(args);
    EXPECT_EQ(r.exit_code, 1) << want;
    EXPECT_TRUE(one_line(r.err)) << r.err;
    EXPECT_NE(r.err.find(want), std::string::npos) << r.err;
  }
}

// A --connect that nobody answers is said once, and the frames are still rendered.
TEST(Cli, ConnectWithNothingListeningSaysSoOnce) {
  test::TempDir dir;
  test::write_text(dir.file("s.json"), R"({"frames": [{"select": ["door"]}, {}, {}, {}, {}, {}, {}, {}, {}, {}]})");
  const std::string endpoint = "tcp://127.0.0.1:" + std::to_string(test::free_port());
  const auto r =
      test::run_interact({"--headless", "--size", "24x12", "--script", dir.file("s.json"), "--min-frame-ms",
                          "450", "--stats-only", "--connect", endpoint, "--out", dir.file("o")});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  const std::string said = "no precompute node answers at " + endpoint;
  const auto first = r.err.find(said);
  ASSERT_NE(first, std::string::npos) << r.err;
  EXPECT_EQ(r.err.find(said, first + 1), std::string::npos) << "said more than once: " << r.err;
}

// A script that runs to its end says so in one line: frames, their modes, where the files are.
TEST(Cli, AScriptEndsWithOneSummaryLine) {
  test::TempDir dir;
  test::write_text(dir.file("s.json"),
                   R"({"frames": [{"select": ["door"]}, {"translate": {"object": "door", "by": [0.1, 0, 0]}}, {}]})");
  const auto r = test::run_interact({"--headless", "--size", "24x12", "--script", dir.file("s.json"), "--out", dir.file("o")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(one_line(r.out)) << r.out;
  EXPECT_EQ(r.out.rfind("script: 3 frames (", 0), 0u) << r.out;
  EXPECT_NE(r.out.find("split 2"), std::string::npos) << r.out;  // then one refinement pass at rest
  EXPECT_NE(r.out.find("; frames and stats.json in " + dir.file("o")), std::string::npos) << r.out;
}

// A still does not wait for the precompute node; where the node gave it nothing, it says
// that it was traced here rather than ignoring --connect in silence.
TEST(Cli, AStillTracedWithoutThePrecomputeNodeSaysSo) {
  test::TempDir dir;
  const std::string endpoint = "tcp://127.0.0.1:" + std::to_string(test::free_port());
  const auto r = test::run_interact(
      {"--headless", "--size", "24x12", "--spp", "2", "--connect", endpoint, "--out", dir.file("s.png")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("the still was traced here, not by the precompute node at " + endpoint), std::string::npos)
      << r.err;
}

TEST(Cli, ListObjectsPrintsOneObjectALine) {
  const auto r = test::run_interact({"--scene", "demo", "--list-objects"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const SceneDesc demo = demo_scene();
  for (std::size_t i = 0; i < demo.objects.size(); ++i) {
    const std::string want = demo.objects[i].name + " id=" + std::to_string(i) +
                             " triangles=" + std::to_string(demo.objects[i].mesh.triangle_count()) + " bounds=[";
    EXPECT_NE(r.out.find(want), std::string::npos) << want;
  }
  EXPECT_NE(r.out.find("group door: door door_handle"), std::string::npos);
}

TEST(Cli, HeadlessExrEqualsTheInProcessTrace) {
  test::TempDir dir;
  const auto r = test::run_interact({"--scene", "demo", "--headless", "--size", "80x45", "--depth", "2",
                                     "--spp", "1", "--out", dir.file("f.exr")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Image written = read_exr(dir.file("f.exr"));
  Scene scene(demo_scene());
  const Image want = Tracer(scene, 2).render(scene.camera(), 80, 45);
  EXPECT_EQ(max_abs_diff(written, want), 0.0f);
}

TEST(Cli, HeadlessPngAndHalfExr) {
  test::TempDir dir;
  ASSERT_EQ(test::run_interact({"--headless", "--size", "40x30", "--out", dir.file("f.png")}).exit_code, 0);
  const Image8 png = read_png(dir.file("f.png"));
  EXPECT_EQ(png.width, 40);
  EXPECT_EQ(png.height, 30);
  ASSERT_EQ(test::run_interact({"--headless", "--size", "40x30", "--exr-half", "--out", dir.file("h.exr")})
                .exit_code,
            0);
  EXPECT_EQ(read_exr(dir.file("h.exr")).width(), 40);
}

TEST(Cli, WithoutADisplayItSaysSoAndFails) {
  const auto r = test::run_interact({"--scene", "demo"}, {"DISPLAY", "WAYLAND_DISPLAY"});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_TRUE(one_line(r.err)) << r.err;
  EXPECT_NE(r.err.find("display"), std::string::npos) << r.err;
}

TEST(Cli, BadInputIsOneLineAndNonZero) {
  test::TempDir dir;
  test::write_text(dir.file("broken.gltf"), "{ not json");
  const std::vector<std::vector<std::string>> cases = {
      {"--scene", dir.file("broken.gltf"), "--list-objects"},
      {"--scene", dir.file("missing.gltf"), "--list-objects"},
      {"--headless", "--size", "12by7", "--out", dir.file("x.png")},
      {"--headless", "--depth", "99", "--out", dir.file("x.png")},
      {"--headless", "--out", dir.file("x.tiff")},
      {"--headless"},
      {"--no-such-option"},
  };
  for (const auto& args : cases) {
    const auto r = test::run_interact(args);
    SCOPED_TRACE(args.front() + " " + (args.size() > 1 ? args[1] : ""));
    EXPECT_NE(r.exit_code, 0);
    EXPECT_TRUE(one_line(r.err)) << r.err;
    EXPECT_EQ(r.err.rfind("interact_node: ", 0), 0u) << r.err;
  }
  const auto r = test::run_interact({"--scene", dir.file("broken.gltf"), "--list-objects"});
  EXPECT_NE(r.err.find(dir.file("broken.gltf")), std::string::npos) << r.err;
}

}  // namespace
}  // namespace splitray

namespace splitray {
namespace {

const char* kDoorScript = R"({"frames": [
  {"select": ["door"]},
  {"rotate": {"object": "door", "axis": [0, 1, 0], "deg": 25, "pivot": [0.7, 0.4, 0.9]}},
  {},
  {"translate": {"object": "door", "by": [0.1, 0.0, 0.2]}},
  {"translate": {"object": "glass_ball", "by": [-0.5, 0.0, 0.0]}},
  {"select": ["glass_ball", "door"], "rotate": {"object": "glass_ball", "axis": [0, 1, 0], "deg": 30}},
  {"camera": {"eye": [5.5, 2.5, 7.0]}},
  {"select": []}
]})";

TEST(CliScript, SplitFramesEqualFullFrames) {
  test::TempDir dir;
  test::write_text(dir.file("s.json"), kDoorScript);
  for (const char* depth : {"1", "2"}) {
    const std::string split = dir.file(std::string("split") + depth), full = dir.file(std::string("full") + depth);
    auto r = test::run_interact({"--headless", "--size", "96x54", "--depth", depth, "--script",
                                 dir.file("s.json"), "--out", split, "--max-spp", "1"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    r = test::run_interact({"--headless", "--size", "96x54", "--depth", depth, "--script", dir.file("s.json"),
                            "--out", full, "--max-spp", "1", "--mode", "full"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    for (int i = 0; i < 8; ++i) {
      char name[32];
      std::snprintf(name, sizeof name, "/frame_%04d.exr", i);
      const Image a = read_exr(split + name), b = read_exr(full + name);
      EXPECT_LE(max_abs_diff(a, b), 1e-4f) << "depth " << depth << " frame " << i;
    }
    const std::string stats = test::read_text(split + "/stats.json");
    for (const char* key : {"\"precompute_ms\"", "\"update_ms\"", "\"o_coverage\"", "\"mode\": \"split\""})
      EXPECT_NE(stats.find(key), std::string::npos) << key;
    EXPECT_NE(test::read_text(full + "/stats.json").find("\"full_ms\""), std::string::npos);
  }
}

TEST(CliScript, GBufferAndDebugOutputs) {
  test::TempDir dir;
  test::write_text(dir.file("s.json"), kDoorScript);
  const auto r = test::run_interact({"--headless", "--size", "64x36", "--script", dir.file("s.json"), "--out",
                                     dir.file("o"), "--gbuffer-out", dir.file("g.exr"), "--debug-out",
                                     dir.file("d.png")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto names = exr_channel_names(dir.file("g.exr"));
  for (const char* want : {"R", "G", "B", "P.X", "P.Y", "P.Z", "Z", "N.X", "N.Y", "N.Z", "objectId", "materialId",
                           "reflection.P.X", "reflection.Z", "reflection.N.Z", "reflection.objectId", "uv.U", "uv.V",
                           "albedo.R", "albedo.G", "albedo.B"})
    EXPECT_NE(std::find(names.begin(), names.end(), want), names.end()) << want;
  EXPECT_EQ(read_png(dir.file("d.png")).width, 64);
}

TEST(CliScript, BadScriptsNameTheEntry) {
  test::TempDir dir;
  const std::vector<std::pair<std::string, std::string>> cases = {
      {R"({"frames": [{}, {"select": ["dor"]}]})", "frame 1"},
      {R"({"frames": [{}, {}, {"translate": {"object": "door", "by": [1, 2]}}]})", "frame 2"},
      {R"({"frames": [{"rotate": {"object": "door", "axis": [0, 0, 0], "deg": 5}}]})", "frame 0"},
      {R"({"frames": [{"camera": {"fov_deg": "wide"}}]})", "frame 0"},
      {R"({"frames": [{"jump": 3}]})", "frame 0"},
      {R"({"frames": {}})", "frames"},
      {R"({"frames": [)", "JSON"},
  };
  for (std::size_t i = 0; i < cases.size(); ++i) {
    const std::string path = dir.file("bad" + std::to_string(i) + ".json");
    test::write_text(path, cases[i].first);
    const auto r =
        test::run_interact({"--headless", "--size", "16x16", "--script", path, "--out", dir.file("o")});
    EXPECT_NE(r.exit_code, 0) << cases[i].first;
    EXPECT_TRUE(one_line(r.err)) << r.err;
    EXPECT_NE(r.err.find(cases[i].second), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(path), std::string::npos) << r.err;
  }
}

}  // namespace
}  // namespace splitray

namespace splitray {
namespace {

TEST(CliScript, CameraMovesWarpBetweenPrecomputes) {
  test::TempDir dir;
  test::write_text(dir.file("s.json"), R"({"frames": [
    {"select": ["door"]},
    {"camera": {"target": [0.05, 0.9, 0.0]}},
    {"camera": {"target": [0.10, 0.9, 0.0]}},
    {"camera": {"target": [0.15, 0.9, 0.0]}},
    {"camera": {"target": [0.20, 0.9, 0.0]}},
    {}
  ]})");
  const auto r = test::run_interact({"--headless", "--size", "96x54", "--script", dir.file("s.json"), "--out",
                                     dir.file("o"), "--frames-per-precompute", "4", "--max-spp", "1"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto stats = nlohmann::json::parse(test::read_text(dir.file("o") + "/stats.json"));
  std::vector<std::string> modes;
  for (const auto& f : stats["frames"]) modes.push_back(f["mode"]);
  // Precompute, three warped camera moves, then a precompute again, and an exact frame.
  EXPECT_EQ(modes, (std::vector<std::string>{"split", "warped", "warped", "warped", "split", "split"}));
  EXPECT_TRUE(stats["frames"][1].contains("holes"));
  EXPECT_EQ(stats["frames"][3]["frames_since_precompute"], 3);
  // Exact frames still equal the full trace.
  ASSERT_EQ(test::run_interact({"--headless", "--size", "96x54", "--script", dir.file("s.json"), "--out",
                                dir.file("f"), "--mode", "full", "--max-spp", "1"})
                .exit_code,
            0);
  for (int i : {0, 4, 5}) {
    char name[32];
    std::snprintf(name, sizeof name, "/frame_%04d.exr", i);
    EXPECT_LE(max_abs_diff(read_exr(dir.file("o") + name), read_exr(dir.file("f") + name)), 1e-4f) << i;
  }
}

}  // namespace
}  // namespace splitray
