// The shipped demo file and the demo builder are the same scene.
#include <gtest/gtest.h>

#include "core/scene_builders.h"
#include "core/scene_io.h"

namespace splitray {
namespace {

TEST(DemoScene, HasThePartsOfThePapersFigures) {
  const SceneDesc s = demo_scene();
  for (const char* name : {"body", "door", "door_handle", "window", "mirror", "glass_ball", "floor"})
    EXPECT_NO_THROW(s.resolve(name)) << name;
  EXPECT_EQ(s.resolve("door").size(), 2u);  // the door moves with its handle
  EXPECT_EQ(s.lights.size(), 2u);
  bool mirror = false, glass = false;
  for (const Material& m : s.materials) {
    mirror |= m.reflectance.x > 0.5f;
    glass |= m.transmission.x > 0.5f;
  }
  EXPECT_TRUE(mirror);
  EXPECT_TRUE(glass);
  EXPECT_NO_THROW(s.validate());
}

TEST(DemoScene, ShippedFileEqualsTheBuilder) {
  const SceneDesc file = load_scene_file(std::string(SPLITRAY_SCENES_DIR) + "/demo.gltf");
  const SceneDesc built = demo_scene();
  ASSERT_EQ(file.objects.size(), built.objects.size());
  for (std::size_t i = 0; i < built.objects.size(); ++i) {
    EXPECT_EQ(file.objects[i].name, built.objects[i].name);
    EXPECT_EQ(file.objects[i].mesh, built.objects[i].mesh) << built.objects[i].name;
    for (int c = 0; c < 4; ++c)
      for (int r = 0; r < 4; ++r)
        EXPECT_NEAR(file.objects[i].transform[c][r], built.objects[i].transform[c][r], 1e-5f);
  }
  EXPECT_EQ(file.materials, built.materials);
  EXPECT_EQ(file.lights.size(), built.lights.size());
  EXPECT_EQ(file.resolve("door"), built.resolve("door"));
  EXPECT_EQ(file.resolve("car").size(), built.resolve("car").size());
  EXPECT_EQ(file.ambient, built.ambient);
  EXPECT_EQ(file.background, built.background);
}

}  // namespace
}  // namespace splitray
