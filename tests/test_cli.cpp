// interact_node as a user runs it: a real process, its exit code, its output files.
#include <algorithm>
#include <cstdio>

#include <gtest/gtest.h>

#include "image.h"
#include "scene.h"
#include "scene_builders.h"
#include "test_util.h"
#include "tracer.h"

namespace splitray {
namespace {

const std::string kNode = SPLITRAY_INTERACT_NODE;

test::ProcessResult node(std::vector<std::string> args, const std::vector<std::string>& unset_env = {}) {
  args.insert(args.begin(), kNode);
  return test::run_process(args, unset_env);
}

bool one_line(const std::string& s) { return !s.empty() && s.find('\n') == s.size() - 1; }

TEST(Cli, HelpListsTheOptions) {
  const auto r = node({"--help"});
  EXPECT_EQ(r.exit_code, 0);
  for (const char* opt : {"--scene", "--headless", "--size", "--depth", "--out", "--list-objects"})
    EXPECT_NE(r.out.find(opt), std::string::npos) << opt;
}

TEST(Cli, ListObjectsPrintsOneObjectALine) {
  const auto r = node({"--scene", "demo", "--list-objects"});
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
  const auto r = node({"--scene", "demo", "--headless", "--size", "80x45", "--depth", "2", "--out", dir.file("f.exr")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Image written = read_exr(dir.file("f.exr"));
  Scene scene(demo_scene());
  const Image want = Tracer(scene, 2).render(scene.camera(), 80, 45);
  EXPECT_EQ(max_abs_diff(written, want), 0.0f);
}

TEST(Cli, HeadlessPngAndHalfExr) {
  test::TempDir dir;
  ASSERT_EQ(node({"--headless", "--size", "40x30", "--out", dir.file("f.png")}).exit_code, 0);
  const Image8 png = read_png(dir.file("f.png"));
  EXPECT_EQ(png.width, 40);
  EXPECT_EQ(png.height, 30);
  ASSERT_EQ(node({"--headless", "--size", "40x30", "--exr-half", "--out", dir.file("h.exr")}).exit_code, 0);
  EXPECT_EQ(read_exr(dir.file("h.exr")).width(), 40);
}

TEST(Cli, WithoutADisplayItSaysSoAndFails) {
  const auto r = node({"--scene", "demo"}, {"DISPLAY", "WAYLAND_DISPLAY"});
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
    const auto r = node(args);
    SCOPED_TRACE(args.front() + " " + (args.size() > 1 ? args[1] : ""));
    EXPECT_NE(r.exit_code, 0);
    EXPECT_TRUE(one_line(r.err)) << r.err;
    EXPECT_EQ(r.err.rfind("interact_node: ", 0), 0u) << r.err;
  }
  const auto r = node({"--scene", dir.file("broken.gltf"), "--list-objects"});
  EXPECT_NE(r.err.find(dir.file("broken.gltf")), std::string::npos) << r.err;
}

}  // namespace
}  // namespace splitray
