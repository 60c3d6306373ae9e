// The paper's interaction path against the full trace: the most important tests of the
// project. For a camera at rest, every frame of the split path must equal the full Whitted
// trace of the same scene state, max |difference| <= 1e-4 on every pixel, at any depth.
#include <gtest/gtest.h>

#include <bit>
#include <functional>
#include <glm/gtc/matrix_transform.hpp>
#include <random>

#include "core/culling.h"
#include "core/error.h"
#include "core/precompute.h"
#include "core/scene_builders.h"
#include "core/scene_look.h"
#include "core/split_update.h"
#include "tests/test_util.h"

namespace splitray {
namespace {

constexpr int kSplitW = 96, kSplitH = 72;
using test::kTolerance;

using Move = std::function<void(Scene&, const std::vector<ObjectId>&)>;

glm::mat4 about(const glm::vec3& pivot, const glm::vec3& axis, float deg) {
  return glm::translate(glm::mat4(1.0f), pivot) * glm::rotate(glm::mat4(1.0f), glm::radians(deg), glm::normalize(axis)) *
         glm::translate(glm::mat4(1.0f), -pivot);
}

void apply(Scene& scene, const std::vector<ObjectId>& ids, const glm::mat4& m) {
  for (ObjectId id : ids) scene.set_transform(id, m * scene.transform(id));
}

Move translate_by(glm::vec3 by) {
  return [by](Scene& s, const std::vector<ObjectId>& o) { apply(s, o, glm::translate(glm::mat4(1.0f), by)); };
}

Move rotate_about(glm::vec3 pivot, glm::vec3 axis, float deg) {
  return [=](Scene& s, const std::vector<ObjectId>& o) { apply(s, o, about(pivot, axis, deg)); };
}

struct Totals {
  std::uint64_t o_pixels = 0, updated = 0;
};

// Precomputes once for `names`, then after each move compares the split frame with the
// full trace, for each depth.
Totals expect_exact(const SceneDesc& desc, const std::vector<std::string>& names, const std::vector<Move>& moves,
                    std::vector<int> depths = {1, 2, 3, 5, 8}) {
  Totals totals;
  for (int depth : depths) {
    Scene scene(desc);
    std::vector<ObjectId> o;
    for (const auto& n : names) {
      const auto ids = scene.desc().resolve(n);
      o.insert(o.end(), ids.begin(), ids.end());
    }
    const Camera camera = scene.camera();
    auto g = precompute(scene, camera, kSplitW, kSplitH, depth, o);
    SplitFrame frame(scene, g);
    const Tracer full(scene, depth);
    for (std::size_t i = 0; i <= moves.size(); ++i) {
      if (i > 0) moves[i - 1](scene, g->state.selection);
      const UpdateStats st = frame.update();
      totals.o_pixels += st.o_pixels;
      totals.updated += st.updated_pixels;
      const Image want = full.render(camera, kSplitW, kSplitH);
      const float diff = max_abs_diff(frame.image(), want);
      EXPECT_LE(diff, kTolerance) << "depth " << depth << ", after move " << i;
      if (diff > kTolerance) return totals;
    }
  }
  return totals;
}

std::vector<Move> random_moves(unsigned seed, int count, float reach) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::vector<Move> moves;
  for (int i = 0; i < count; ++i) {
    const glm::vec3 by{u(rng) * reach, u(rng) * reach * 0.5f, u(rng) * reach};
    const glm::vec3 axis{u(rng), u(rng), u(rng) + 1.5f};
    const glm::vec3 pivot{u(rng), u(rng) + 0.5f, u(rng)};
    const float deg = 90.0f * u(rng);
    moves.push_back([=](Scene& s, const std::vector<ObjectId>& o) {
      apply(s, o, glm::translate(glm::mat4(1.0f), by) * about(pivot, axis, deg));
    });
  }
  return moves;
}

TEST(Exactness, DemoDoorOpensAndMoves) {
  const glm::vec3 hinge{0.7f, 0.4f, 0.9f};
  std::vector<Move> moves = {rotate_about(hinge, {0, 1, 0}, 20), rotate_about(hinge, {0, 1, 0}, 25),
                             translate_by({0.1f, 0.0f, 0.3f}), rotate_about(hinge, {0, 1, 0}, -60)};
  for (auto& m : random_moves(1, 4, 1.0f)) moves.push_back(m);
  const Totals t = expect_exact(demo_scene(), {"door"}, moves);
  EXPECT_GT(t.o_pixels, 0u);
  EXPECT_GT(t.updated, 0u);
}

// A projection wall's view: the eye off the screen's axis (an off-axis frustum), exact too.
// What a file without lights gets: the rig (its fill and rim cast no shadow rays, which O
// then cannot block either) and the headlight, over the sky gradient.
TEST(Exactness, RigAndHeadlightOverTheSky) {
  for (LightsMode mode : {LightsMode::Rig, LightsMode::Headlight}) {
    SceneDesc desc = stress_scene();
    desc.lights.clear();
    desc.background_given = false;
    apply_look(desc, {mode, UpAxis::Y});
    ASSERT_EQ(desc.lighting, mode == LightsMode::Rig ? "rig" : "headlight");
    const Totals t = expect_exact(desc, {"probe"}, random_moves(7, 4, 0.8f), {1, 3});
    EXPECT_GT(t.updated, 0u) << lights_mode_name(mode);
  }
}

// The ground apply_look() lays is an object like any other: O casts its shadow on it in R,
// and it can be O itself.
TEST(Exactness, TheGroundIsAnObjectLikeAnyOther) {
  SceneDesc desc = stress_scene();
  desc.lights.clear();
  desc.background_given = false;
  apply_look(desc, {.ground = GroundMode::On});
  ASSERT_TRUE(desc.objects.back().ground);
  const Totals t = expect_exact(desc, {"probe"}, random_moves(11, 4, 0.8f), {1, 3});
  EXPECT_GT(t.updated, 0u);
  expect_exact(desc, {desc.objects.back().name}, {translate_by({0.0f, -0.05f, 0.0f})}, {1, 3});
}

// Textures and vertex colours: a checkered, textured O moved over a textured floor seen
// in the mirror; the filter width follows each ray's cone through the mirror too.
TEST(Exactness, TexturedObjectOverATexturedFloorInAMirror) {
  SceneDesc desc = stress_scene();
  add_checker_textures(desc, {"floor", "probe"}, 16);
  // And the probe clear-coated: a Fresnel mirror term over its texture.
  for (MaterialId m : desc.objects[desc.resolve("probe")[0]].mesh.materials) desc.materials[m].clearcoat = 0.8f;
  const Totals t = expect_exact(desc, {"probe"}, random_moves(11, 4, 0.8f), {1, 3});
  EXPECT_GT(t.updated, 0u);
}

// Alpha-masked cut-outs, in O and in R: every query answers through the same filter.
TEST(Exactness, AlphaMaskedCutOutsInOAndInR) {
  SceneDesc desc = stress_scene();
  add_checker_textures(desc, {"floor", "probe", "shade"}, 16);
  add_checker_cutouts(desc, {"probe", "shade"}, 6);
  const Totals t = expect_exact(desc, {"probe"}, random_moves(5, 4, 0.8f), {1, 3});
  EXPECT_GT(t.updated, 0u);
}

// Blended surfaces (alphaMode BLEND), in O and in R: the light they do not cover goes on
// straight, a child ray like any other.
TEST(Exactness, BlendedSurfacesInOAndInR) {
  SceneDesc desc = stress_scene();
  add_checker_textures(desc, {"floor", "probe", "shade"}, 16);
  add_checker_cutouts(desc, {"probe", "shade"}, 6, AlphaMode::Blend);
  const Totals t = expect_exact(desc, {"probe"}, random_moves(13, 4, 0.8f), {1, 3});
  EXPECT_GT(t.updated, 0u);
}

TEST(Exactness, OffAxisWallView) {
  SceneDesc desc = demo_scene();
  desc.camera = Camera{.eye = {0.9f, 1.6f, 6.5f},
                       .screen = Screen{{-2.5f, -0.4f, 3.0f}, {2.5f, -0.4f, 3.0f}, {-2.5f, 2.6f, 3.0f}}};
  const glm::vec3 hinge{0.7f, 0.4f, 0.9f};
  const Totals t = expect_exact(desc, {"door"},
                                {rotate_about(hinge, {0, 1, 0}, 30), translate_by({0.1f, 0.0f, 0.3f})}, {1, 2});
  EXPECT_GT(t.o_pixels, 0u);
  EXPECT_GT(t.updated, 0u);
}

TEST(Exactness, DemoGlassBallAndWholeCar) {
  expect_exact(demo_scene(), {"glass_ball"}, random_moves(2, 4, 1.5f));
  expect_exact(demo_scene(), {"car"}, random_moves(3, 3, 0.8f));
}

// A pixel's tree: its node count and its deepest level.
std::pair<std::size_t, int> tree_size(const GBuffer& g, std::size_t first) {
  int open[kMaxDepth + 1], top = 0, deepest = 0;
  open[top++] = 1;
  std::size_t node = first;
  while (top > 0) {
    if (open[top - 1] == 0) {
      --top;
      continue;
    }
    --open[top - 1];
    deepest = std::max(deepest, top - 1);
    if (g.children[node]) open[top++] = std::popcount(g.children[node]);
    ++node;
  }
  return {node - first, deepest};
}

// Deep trees: the demo's glass ball in front of its mirror at depth 8 holds pixels whose
// trees reach the depth limit with tens of nodes (total internal reflection prunes them),
// beside pixels of a single node;
// both are exact while the ball, the door or the mirror moves.
TEST(Exactness, DeepAndSingleNodeTreesAtDepth8) {
  Scene scene(demo_scene());
  auto g = precompute(scene, scene.camera(), kSplitW, kSplitH, 8, scene.desc().resolve("door"));
  std::size_t largest = 0, single = 0;
  int deepest = 0;
  for (std::size_t t = 0; t < g->tiles(); ++t)
    g->for_each_tree(t, [&](const TreeAt& at) {
      const auto [nodes, level] = tree_size(*g, at.first);
      largest = std::max(largest, nodes);
      deepest = std::max(deepest, level);
      single += nodes == 1;
    });
  EXPECT_EQ(deepest, 8);
  EXPECT_GE(largest, 40u);
  EXPECT_GT(single, 0u);
  // Far fewer nodes than dense trees: the cost follows the rays traced.
  EXPECT_LT(g->nodes(), g->pixels() * 8);
  for (const char* o : {"glass_ball", "mirror"}) expect_exact(demo_scene(), {o}, random_moves(8, 3, 0.6f), {8});
}

TEST(Exactness, ObjectReflectedInAMirrorOfR) {
  std::vector<Move> moves = {translate_by({0.3f, 0.0f, -0.5f}), translate_by({-0.6f, 0.2f, 0.0f}),
                             translate_by({0.0f, 0.0f, -0.9f})};
  const Totals t = expect_exact(stress_scene(), {"probe"}, moves);
  EXPECT_GT(t.updated, 0u);
}

TEST(Exactness, ObjectBehindGlassOfR) {
  // The slab spans x 1.2..2.6 at z 0.8..1.0, between the camera and the probe's new place.
  std::vector<Move> moves = {translate_by({2.3f, 0.0f, 0.9f}), translate_by({0.0f, 0.3f, 0.0f}),
                             translate_by({-0.3f, 0.0f, 0.1f})};
  expect_exact(stress_scene(), {"probe"}, moves);
}

TEST(Exactness, ObjectCastsAShadowOnR) {
  std::vector<Move> moves = {translate_by({0.0f, 0.8f, 0.0f}), translate_by({-0.5f, 0.3f, 0.5f}),
                             translate_by({0.2f, -0.4f, 0.2f})};
  const Totals t = expect_exact(stress_scene(), {"ball"}, moves);
  EXPECT_GT(t.updated, 0u);
}

TEST(Exactness, ObjectShadowsAReflectedPoint) {
  // The floor in front of the mirror, seen in the mirror, under the probe's shadow.
  std::vector<Move> moves = {translate_by({0.4f, 0.5f, -1.2f}), translate_by({0.3f, 0.0f, 0.0f}),
                             translate_by({0.0f, 0.4f, 0.2f})};
  expect_exact(stress_scene(), {"probe"}, moves);
}

TEST(Exactness, ObjectInsideTheShadowOfR) {
  // Under the shade, which blocks the lamp: the probe gets no lamp light either.
  std::vector<Move> moves = {translate_by({-1.3f, 0.0f, 0.5f}), translate_by({0.0f, 0.5f, 0.0f}),
                             translate_by({0.2f, 0.0f, -0.2f})};
  expect_exact(stress_scene(), {"probe"}, moves);
}

TEST(Exactness, ObjectOverlapsR) {
  // Through the floor and into the mirror and the slab.
  std::vector<Move> moves = {translate_by({0.0f, -0.5f, 0.0f}), translate_by({0.4f, 0.3f, -1.7f}),
                             translate_by({2.0f, 0.0f, 2.2f})};
  expect_exact(stress_scene(), {"probe"}, moves);
}

TEST(Exactness, ObjectMovedFarAway) {
  std::vector<Move> moves = {translate_by({100.0f, 0.0f, -100.0f}), translate_by({0.0f, 1000.0f, 0.0f}),
                             translate_by({-100.0f, -1000.0f, 100.0f})};
  expect_exact(stress_scene(), {"probe"}, moves);
}

TEST(Exactness, ObjectRotatedAboutAPivot) {
  std::vector<Move> moves;
  for (float deg : {15.0f, 30.0f, 45.0f, 90.0f, -120.0f})
    moves.push_back(rotate_about({0.2f, 0.0f, -1.0f}, {0.2f, 1.0f, 0.3f}, deg));
  expect_exact(stress_scene(), {"probe"}, moves);
}

TEST(Exactness, TwoObjectsSelected) {
  expect_exact(stress_scene(), {"probe", "ball"}, random_moves(4, 5, 1.2f));
}

TEST(Exactness, ManyRandomTransforms) {
  expect_exact(stress_scene(), {"ball"}, random_moves(5, 10, 2.0f));
  expect_exact(stress_scene(), {"probe"}, random_moves(6, 10, 2.0f));
}

TEST(Exactness, NothingSelectedIsTheFullTrace) {
  Scene scene(stress_scene());
  auto g = precompute(scene, scene.camera(), kSplitW, kSplitH, 2, {});
  SplitFrame frame(scene, g);
  frame.update();
  EXPECT_EQ(max_abs_diff(frame.image(), Tracer(scene, 2).render(scene.camera(), kSplitW, kSplitH)), 0.0f);
}

TEST(SplitState, AGBufferServesOnlyItsOwnState) {
  Scene scene(stress_scene());
  const auto probe = scene.desc().resolve("probe");
  const auto floor = scene.desc().resolve("floor");
  auto g = precompute(scene, scene.camera(), kSplitW, kSplitH, 1, probe);
  const ViewState& st = g->state;
  EXPECT_TRUE(st.serves(scene, scene.camera(), kSplitW, kSplitH, 1, probe));
  apply(scene, probe, glm::translate(glm::mat4(1.0f), {0.5f, 0, 0}));  // O may move
  EXPECT_TRUE(st.serves(scene, scene.camera(), kSplitW, kSplitH, 1, probe));
  Camera moved = scene.camera();
  moved.eye.x += 0.01f;
  EXPECT_FALSE(st.serves(scene, moved, kSplitW, kSplitH, 1, probe));
  EXPECT_FALSE(st.serves(scene, scene.camera(), kSplitW, kSplitH, 2, probe));
  EXPECT_FALSE(st.serves(scene, scene.camera(), kSplitW + 1, kSplitH, 1, probe));
  EXPECT_FALSE(st.serves(scene, scene.camera(), kSplitW, kSplitH, 1, floor));
  SplitFrame frame(scene, g);
  EXPECT_NO_THROW(frame.update());
  apply(scene, floor, glm::translate(glm::mat4(1.0f), {0, 0.1f, 0}));  // R moved
  EXPECT_FALSE(st.serves(scene, scene.camera(), kSplitW, kSplitH, 1, probe));
  EXPECT_THROW(frame.update(), Error);
}

TEST(SplitMerge, MovingOAwayRestoresTheStoredImage) {
  Scene scene(stress_scene());
  const auto ball = scene.desc().resolve("ball");
  auto g = precompute(scene, scene.camera(), kSplitW, kSplitH, 1, ball);
  SplitFrame frame(scene, g);
  UpdateStats st = frame.update();
  EXPECT_GT(st.o_pixels + st.updated_pixels, 0u);
  apply(scene, ball, glm::translate(glm::mat4(1.0f), {0.0f, -50.0f, 0.0f}));  // under the floor, out of sight
  st = frame.update();
  EXPECT_EQ(st.o_pixels, 0u);
  // I(R) exactly, every old change undone.
  EXPECT_TRUE(std::equal(g->radiance.begin(), g->radiance.end(), frame.image().pixels().begin()));
  for (PixelClass c : frame.classes()) ASSERT_EQ(c, PixelClass::Reused);
}

TEST(GBufferLayout, SparseTreesHoldOnlyTheTracedNodes) {
  EXPECT_EQ(node_count(0), 1);
  EXPECT_EQ(node_count(1), 3);
  EXPECT_EQ(node_count(3), 15);
  Scene scene(demo_scene());
  RayCounts counts;
  auto g = precompute(scene, scene.camera(), 64, 48, 1, scene.desc().resolve("door"), &counts);
  // One node a ray traced: primaries, reflections and refractions.
  EXPECT_EQ(g->nodes(), counts.primary + counts.reflected + counts.refracted);
  EXPECT_EQ(g->dir_oct.size(), g->nodes() - g->pixels());
  EXPECT_EQ(g->tile_start.size(), g->tiles() + 1);
  EXPECT_EQ(g->tile_start.back(), g->nodes());
  EXPECT_TRUE(g->consistent());
  // 12 radiance + 4 primary t, then 5 a node and 6 a secondary node, plus the tiles.
  const double nodes = static_cast<double>(g->nodes()) / static_cast<double>(g->pixels());
  EXPECT_NEAR(g->bytes_per_pixel(), 16.0 + 5.0 * nodes + 6.0 * (nodes - 1.0), 1.5);
  EXPECT_EQ(g->tiles(), 4u * 3u);
  EXPECT_EQ(g->tile_beams.size(), 4u * 3u * 3u);  // secondary + 2 lights per tile
  // Each tile's trees run from its start to the next tile's.
  for (std::size_t t = 0; t < g->tiles(); ++t) {
    std::size_t end = g->tile_start[t];
    g->for_each_tree(t, [&](const TreeAt& at) {
      EXPECT_EQ(at.first, end);
      end = g->subtree_end(at.first);
    });
    EXPECT_EQ(end, g->tile_start[t + 1]);
  }
  EXPECT_NO_THROW(precompute(scene, scene.camera(), 8, 8, kMaxDepth, {}));
  EXPECT_THROW(precompute(scene, scene.camera(), 8, 8, kMaxDepth + 1, {}), Error);
}

TEST(GBufferLayout, EncodingsStayWithinTheCullMargins) {
  std::mt19937 rng(7);
  std::normal_distribution<float> n(0.0f, 1.0f);
  std::uniform_real_distribution<float> t(0.0f, 1000.0f);
  for (int i = 0; i < 20000; ++i) {
    const glm::vec3 d = glm::normalize(glm::vec3(n(rng), n(rng), n(rng)));
    const glm::vec3 back = decode_oct(encode_oct(d));
    ASSERT_LT(glm::length(back - d), 2e-4f) << d.x << " " << d.y << " " << d.z;
    const float x = t(rng);
    const float h = decode_half(encode_half(x));
    ASSERT_GE(h, x);  // lengths round up: a stored segment is never shorter
    ASSERT_LE(h, x * (1.0f + 1e-3f) + 1e-6f);
  }
}

TEST(Culling, BeamTestIsConservative) {
  // Random segments and boxes: whenever the exact segment meets the box, the beam test
  // (with and without margins) must say it may.
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(-3.0f, 3.0f);
  int hits = 0;
  for (int i = 0; i < 50000; ++i) {
    const glm::vec3 org{u(rng), u(rng), u(rng)};
    glm::vec3 dir = glm::normalize(glm::vec3(u(rng), u(rng), u(rng)));
    if (i % 7 == 0) dir.y = 0.0f;  // axis-parallel cases
    const float len = i % 5 == 0 ? std::numeric_limits<float>::infinity() : std::abs(u(rng)) * 2.0f;
    Bounds box;
    box.add(glm::vec3(u(rng), u(rng), u(rng)));
    box.add(box.lo + glm::abs(glm::vec3(u(rng), u(rng), u(rng))));
    const bool exact = ray_may_hit(org, dir, 0.0f, len, box);
    Beam b;
    b.add(org, dir, len);
    if (exact) {
      ++hits;
      ASSERT_TRUE(b.may_hit(box)) << i;
      b.widen(0.01f, 0.01f);
      ASSERT_TRUE(b.may_hit(box)) << i;
      ASSERT_TRUE(segment_may_hit(org, dir, len, 0.0f, 0.0f, box)) << i;
      ASSERT_TRUE(segment_may_hit(org, dir, len, 0.01f, 0.01f, box)) << i;
    }
  }
  EXPECT_GT(hits, 1000);
  // And it culls: a segment that stops short of the box, and one that points away.
  Beam shorter;
  shorter.add({0, 0, 0}, {1, 0, 0}, 1.0f);
  Bounds far;
  far.add({2, -0.5f, -0.5f});
  far.add({3, 0.5f, 0.5f});
  EXPECT_FALSE(shorter.may_hit(far));
  Beam away;
  away.add({0, 0, 0}, {-1, 0, 0}, std::numeric_limits<float>::infinity());
  EXPECT_FALSE(away.may_hit(far));
  EXPECT_FALSE(segment_may_hit({0, 0, 0}, {1, 0, 0}, 1.0f, 0.01f, 0.01f, far));
  EXPECT_FALSE(segment_may_hit({0, 0, 0}, {-1, 0, 0}, std::numeric_limits<float>::infinity(), 0.01f, 0.01f, far));
  EXPECT_FALSE(segment_may_hit({0, 0, 0}, {0, 1, 0}, std::numeric_limits<float>::infinity(), 0.01f, 0.0f, far));
  EXPECT_TRUE(segment_may_hit({0, 0, 0}, {1, 0, 0}, 2.5f, 0.01f, 0.01f, far));
}

TEST(Culling, ABlocksBeamPassesWhateverOneOfItsSegmentsMay) {
  // A block's bounds are the union of its pixels' widened segments: every box that
  // segment_may_hit lets one of them meet, the block's beam must let through; and boxes
  // far from all of them it culls.
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-3.0f, 3.0f), small(0.0f, 0.05f);
  int passed = 0, culled = 0;
  for (int block = 0; block < 2000; ++block) {
    struct Segment {
      glm::vec3 org, dir;
      float smax, pm, dm;
    };
    std::vector<Segment> segments;
    Beam beam;
    const glm::vec3 centre{u(rng), u(rng), u(rng)};
    const int count = block % 3 == 0 ? 16 : 1 + block % 3;  // one or two segments: tight bounds
    for (int i = 0; i < count; ++i) {
      Segment s{centre + 0.1f * glm::vec3(u(rng), u(rng), u(rng)), glm::normalize(glm::vec3(u(rng), u(rng), u(rng))),
                i % 4 == 0 ? std::numeric_limits<float>::infinity() : std::abs(u(rng)), small(rng), small(rng)};
      if (block % 5 == 0) s.dir.x = 0.0f;  // axis-parallel directions
      segments.push_back(s);
      beam.add_segment(s.org, s.dir, s.smax, s.pm, s.dm);
    }
    for (int k = 0; k < 20; ++k) {
      Bounds box;
      if (k % 2 == 0) {
        box.add(glm::vec3(u(rng), u(rng), u(rng)) * 2.0f);
        box.add(box.lo + glm::abs(glm::vec3(u(rng), u(rng), u(rng))) * 0.3f);
      } else {  // a small box by a segment's end, where only the margins reach
        const Segment& s = segments[static_cast<std::size_t>(k) % segments.size()];
        const float t = std::isinf(s.smax) ? 2.0f : s.smax;
        box.add(s.org + t * s.dir + 0.05f * glm::vec3(u(rng), u(rng), u(rng)));
        box.add(box.lo + 0.003f * glm::abs(glm::vec3(u(rng), u(rng), u(rng))));
      }
      bool one = false;
      for (const Segment& s : segments) one = one || segment_may_hit(s.org, s.dir, s.smax, s.pm, s.dm, box);
      const bool all = beam.may_hit(box);
      if (one) {
        ++passed;
        ASSERT_TRUE(all) << block << " " << k;
      } else if (!all) {
        ++culled;
      }
    }
  }
  EXPECT_GT(passed, 300) << culled;
  EXPECT_GT(culled, 3000) << passed;
}

}  // namespace
}  // namespace splitray
