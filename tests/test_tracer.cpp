#include <cstring>

#include <glm/gtc/matrix_transform.hpp>
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include "core/error.h"
#include "core/scene_builders.h"
#include "core/tracer.h"

namespace splitray {
namespace {

Image render_with_threads(const Scene& scene, int threads, int depth) {
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
  return Tracer(scene, depth).render(scene.camera(), 96, 54);
}

TEST(Tracer, SameImageWhateverTheThreadCount) {
  Scene scene(demo_scene());
  const Image one = render_with_threads(scene, 1, 2);
  for (int threads : {2, 3, 8}) {
    const Image many = render_with_threads(scene, threads, 2);
    ASSERT_EQ(many.pixels().size(), one.pixels().size());
    EXPECT_EQ(std::memcmp(many.pixels().data(), one.pixels().data(), one.pixels().size() * sizeof(glm::vec3)), 0)
        << threads << " threads";
  }
}

TEST(Tracer, DeeperRaysAddReflectionsAndCountRays) {
  Scene scene(demo_scene());
  RayCounts c0, c1, c4;
  const Image d0 = Tracer(scene, 0).render(scene.camera(), 64, 36, &c0);
  const Image d1 = Tracer(scene, 1).render(scene.camera(), 64, 36, &c1);
  const Image d4 = Tracer(scene, 4).render(scene.camera(), 64, 36, &c4);
  EXPECT_EQ(c0.primary, 64u * 36u);
  EXPECT_EQ(c0.reflected + c0.refracted, 0u);
  EXPECT_GT(c1.reflected, 0u);  // the mirror, the paint, the glass
  EXPECT_GT(c1.refracted, 0u);
  EXPECT_GT(c4.reflected + c4.refracted, c1.reflected + c1.refracted);
  EXPECT_GT(max_abs_diff(d0, d1), 0.01f);
  EXPECT_GT(max_abs_diff(d1, d4), 0.0f);
  for (const auto& p : d4.pixels()) ASSERT_TRUE(std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z));
}

TEST(Tracer, RejectsADepthOutOfRange) {
  Scene scene(demo_scene());
  EXPECT_THROW(Tracer(scene, -1), Error);
  EXPECT_THROW(Tracer(scene, kMaxDepth + 1), Error);
}

TEST(Scene, MovingAnObjectMovesItsHits) {
  Scene scene(demo_scene());
  const ObjectId door = scene.desc().resolve("door").front();
  const Bounds before = scene.world_bounds(door);
  const Ray ray{before.center() + glm::vec3(0, 0, 5), {0, 0, -1}};
  auto hit = intersect(scene.all().handle(), ray);
  ASSERT_TRUE(hit);
  EXPECT_EQ(hit->object, door);
  scene.set_transform(door, glm::translate(scene.transform(door), glm::vec3(0, 10, 0)));
  hit = intersect(scene.all().handle(), ray);
  ASSERT_TRUE(hit);
  EXPECT_NE(hit->object, door);
}

TEST(Scene, InstanceSetsHoldOnlyTheirObjects) {
  Scene scene(demo_scene());
  const ObjectId door = scene.desc().resolve("door").front();
  const InstanceSet& only_door = scene.make_set(std::vector<ObjectId>{door});
  const Ray ray{scene.world_bounds(door).center() + glm::vec3(0, 0, 5), {0, 0, -1}};
  auto hit_all = intersect(scene.all().handle(), ray);
  auto hit_door = intersect(only_door.handle(), ray);
  ASSERT_TRUE(hit_all && hit_door);
  EXPECT_EQ(hit_door->object, door);
  EXPECT_EQ(hit_door->t, hit_all->t);  // bit-identical whatever else is in the set
  EXPECT_EQ(hit_door->prim, hit_all->prim);
  // A moved object moves in every set.
  scene.set_transform(door, glm::translate(scene.transform(door), glm::vec3(0, 10, 0)));
  EXPECT_FALSE(intersect(only_door.handle(), ray));
  scene.release_set(only_door);
}

}  // namespace
}  // namespace splitray
