#include <functional>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/names.h"
#include "core/scene_builders.h"
#include "core/scene_look.h"

namespace splitray {
namespace {

TEST(Names, TakenNamesStayUnique) {
  NameSet names;
  EXPECT_EQ(names.take("door"), "door");
  EXPECT_EQ(names.take("door"), "door.1");
  EXPECT_EQ(names.take("door.1"), "door.1.1");  // a base that was handed out as a suffix
  EXPECT_EQ(names.take("door"), "door.2");
}

TEST(Names, TheNearestNameOfATypo) {
  const std::vector<std::string> known = {"door", "body", "glass_ball", "floor", "iso"};
  EXPECT_EQ(nearest_name("doorr", known), "door");
  EXPECT_EQ(nearest_name("Door", known), "door");  // case
  EXPECT_EQ(nearest_name("glas_ball", known), "glass_ball");
  EXPECT_EQ(nearest_name("isometric", known), "iso");  // starts with it
  EXPECT_EQ(nearest_name("wheel", known), "");         // nothing near
  EXPECT_EQ(nearest_name("x", known), "");
  EXPECT_EQ(did_you_mean("flor", known), "; did you mean 'floor'?");
  EXPECT_EQ(did_you_mean("wheel", known), "");
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(Names, AMisspelledObjectOrOptionGetsTheNearestName) {
  const SceneDesc demo = demo_scene();
  EXPECT_EQ(error_of([&] { demo.resolve("doorr"); }), "no object or group named 'doorr'; did you mean 'door'?");
  const std::string view = error_of([] { parse_view_preset("isometric"); });
  EXPECT_NE(view.find("--camera expects a view"), std::string::npos) << view;
  EXPECT_NE(view.find("did you mean 'iso'?"), std::string::npos) << view;
  EXPECT_NE(error_of([] { parse_lights_mode("rigg"); }).find("did you mean 'rig'?"), std::string::npos);
  EXPECT_NE(error_of([] { load_scene("demoo"); }).find("nor a built-in scene (demo, stress, mirrors); did you mean 'demo'?"),
            std::string::npos);
}

}  // namespace
}  // namespace splitray
