#include <cstdio>
#include <cstring>
#include <limits>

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

// The full tracer asks the primary rays of sample 0 alone, as the split path does, and
// those of the other samples in packets (intersect_packet), their hits' shadow rays a
// packet a light (occluded_packet). A packet's answer is
// intersect()'s for the same ray, bit for bit, but where Embree's two paths may choose
// differently: between two surfaces at the same distance (to a few ulps: the cut-out door
// lies on the body, which the single-ray path tends to find first), and, rarely, at the
// edge two triangles share, which the single-ray test is not watertight on. Sample 0's
// image must be, pixel for pixel, that of rays traced alone. The size leaves blocks cut
// short at the right and bottom edges.
TEST(Tracer, PacketsAnswerAsRaysAskedAlone) {
  SceneDesc textured = demo_scene();
  add_checker_textures(textured, {"floor", "body", "door"});
  SceneDesc cut_out = textured;  // alpha-tested hits go through the filter in packets too
  add_checker_cutouts(cut_out, {"door"});
  const std::pair<const char*, SceneDesc> scenes[] = {{"demo", demo_scene()},
                                                      {"mirrors", mirrors_scene()},
                                                      {"stress", stress_scene()},
                                                      {"textured", textured},
                                                      {"cut out", cut_out}};
  const int width = 203, height = 115;
  std::size_t asked = 0, ties = 0, cracks = 0, shadows_asked = 0, shadow_cracks = 0;
  for (const auto& [name, desc] : scenes) {
    Scene scene(desc);
    const Tracer tracer(scene, 3);
    const CameraRays rays(scene.camera(), width, height);
    for (std::uint32_t sample = 0; sample < 4; ++sample) {
      const glm::vec2 sub = sample_offset(sample);
      for (int y = 0; y < height; y += 2)
        for (int x = 0; x < width; x += kPacketSize / 2) {
          std::vector<Ray> packet;
          for (int dy = 0; dy < 2 && y + dy < height; ++dy)
            for (int dx = 0; dx < kPacketSize / 2 && x + dx < width; ++dx) packet.push_back(rays.primary(x + dx, y + dy, sub));
          std::vector<std::optional<Hit>> hits(packet.size());
          intersect_packet(scene.all().handle(), packet, hits);
          // The hits' shadow rays, a packet a light, as the tracer asks them.
          for (int l = 0; l < static_cast<int>(scene.lights().size()); ++l) {
            std::vector<Ray> shadows;
            for (std::size_t i = 0; i < packet.size(); ++i)
              if (hits[i]) shadows.push_back(shadow_ray(scene, surface_hit(scene, packet[i], *hits[i]), l));
            const std::uint32_t blocked = occluded_packet(scene.all().handle(), shadows);
            for (std::size_t k = 0; k < shadows.size(); ++k, ++shadows_asked)
              if (((blocked >> k) & 1u) != static_cast<std::uint32_t>(occluded(scene.all().handle(), shadows[k]))) {
                ++shadow_cracks;
                std::printf("%s, sample %u, light %d: a shadow ray %s in the packet\n", name, sample, l,
                            (blocked >> k) & 1u ? "blocked" : "unblocked");
              }
          }
          for (std::size_t i = 0; i < packet.size(); ++i, ++asked) {
            const std::optional<Hit> alone = intersect(scene.all().handle(), packet[i]);
            const std::optional<Hit>& a = hits[i];
            const bool same = a.has_value() == alone.has_value() &&
                              (!a || (std::memcmp(&a->t, &alone->t, sizeof(float)) == 0 && a->object == alone->object &&
                                      a->prim == alone->prim && std::memcmp(&a->u, &alone->u, sizeof(float)) == 0 &&
                                      std::memcmp(&a->v, &alone->v, sizeof(float)) == 0));
            if (same) continue;
            // Which surface of two at the same distance (4 ulps) is the closest hit.
            const bool tie = a && alone && std::abs(a->t - alone->t) <= 4.0f * std::numeric_limits<float>::epsilon() * alone->t;
            ++(tie ? ties : cracks);
            if (!tie)
              std::printf("%s, sample %u, pixel %d,%d: a %s in the packet\n", name, sample,
                          x + static_cast<int>(i) % (kPacketSize / 2), y + static_cast<int>(i) / (kPacketSize / 2),
                          a ? "hit" : "miss");
          }
        }
    }

    Image image(width, height);
    tracer.render(scene.camera(), image);
    RayCounts counts;
    for (int y = 0; y < height; ++y)
      for (int x = 0; x < width; ++x) {
        const glm::vec3 alone = tracer.trace(rays.primary(x, y), 0, counts);
        ASSERT_EQ(std::memcmp(&image.at(x, y), &alone, sizeof(glm::vec3)), 0) << name << " pixel " << x << "," << y;
      }
  }
  EXPECT_EQ(asked, std::size_t{5} * 4 * width * height);
  EXPECT_LE(cracks, asked / 100000);  // none in these 467k rays; 1 in 921,600 of the mirrors' at 1280x720
  EXPECT_LE(shadow_cracks, shadows_asked / 100000);
  std::printf("%zu rays, %zu ties between surfaces at the same distance, %zu at triangle edges; %zu shadow rays, %zu "
              "answered otherwise\n",
              asked, ties, cracks, shadows_asked, shadow_cracks);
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
