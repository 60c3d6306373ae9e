// A file opened with no flags: its camera, lights and background decided for it
// (scene_look.h); anti-aliased stills and progressive refinement at rest.
#include <cmath>
#include <set>

#include <glm/gtc/matrix_transform.hpp>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <tbb/global_control.h>

#include "core/camera.h"
#include "core/image.h"
#include "core/scene.h"
#include "core/scene_builders.h"
#include "core/scene_look.h"
#include "interact_node/session.h"
#include "tests/test_util.h"
#include "core/tracer.h"

namespace splitray {
namespace {

constexpr int kLookW = 48, kLookH = 32;

// A box of the size and place a model file might have, without lights or a camera.
SceneDesc bare_model(const glm::vec3& lo, const glm::vec3& hi) {
  SceneDesc s;
  const MaterialId white = s.add_material({.name = "white", .diffuse = glm::vec3(1.0f)});
  add_object(s, "model", box_mesh(lo, hi, white));
  s.camera_given = false;
  s.background_given = false;
  return s;
}

TEST(Look, TheRigLightsExactlyTheFilesWithoutLights) {
  SceneDesc bare = bare_model({-1, 0, -2}, {1, 1, 2});
  apply_look(bare, {});
  EXPECT_EQ(bare.lighting, "rig");
  ASSERT_EQ(bare.lights.size(), 3u);
  int shadowed = 0;
  for (const Light& l : bare.lights) shadowed += l.shadows;
  EXPECT_EQ(shadowed, 1);  // the key alone
  EXPECT_TRUE(bare.sky.has_value());

  // A file with lights keeps them, whatever else it lacks.
  SceneDesc lit = bare_model({-1, 0, -2}, {1, 1, 2});
  lit.lights.push_back({.name = "lamp", .position = {0, 5, 0}, .intensity = glm::vec3(10.0f)});
  const SceneDesc before = lit;
  apply_look(lit, {});
  EXPECT_EQ(lit.lighting, "file");
  EXPECT_EQ(lit.lights, before.lights);

  // Asked for: the rig replaces the file's lights; file keeps none; a headlight follows.
  SceneDesc rig = before;
  apply_look(rig, {LightsMode::Rig, UpAxis::Y});
  EXPECT_EQ(rig.lights.size(), 3u);
  SceneDesc none = bare_model({-1, 0, -2}, {1, 1, 2});
  apply_look(none, {LightsMode::File, UpAxis::Y});
  EXPECT_EQ(none.lighting, "none");
  EXPECT_TRUE(none.lights.empty());
  SceneDesc head = bare_model({-1, 0, -2}, {1, 1, 2});
  apply_look(head, {LightsMode::Headlight, UpAxis::Y});
  ASSERT_EQ(head.lights.size(), 1u);
  EXPECT_TRUE(head.lights[0].follows_eye);
  EXPECT_FALSE(head.lights[0].falls_off);  // the exposure holds wherever the eye goes
  Scene scene(head);
  scene.set_eye({3, 4, 5});
  EXPECT_EQ(scene.lights()[0].position, glm::vec3(3, 4, 5));

  // The built-in demo has its own lights, camera and background.
  const SceneDesc demo = load_scene("demo");
  EXPECT_EQ(demo.lighting, "file");
  EXPECT_EQ(demo.camera, demo_scene().camera);
  EXPECT_FALSE(demo.sky.has_value());
}

TEST(Look, TheRigDoesNotClipTheBrightestDiffuseSurface) {
  // A white sphere seen from every side of the rig: lit, and below white everywhere.
  SceneDesc s;
  const MaterialId white = s.add_material({.name = "white", .diffuse = glm::vec3(1.0f)});
  add_object(s, "ball", sphere_mesh({0, 0, 0}, 1.0f, 48, white));
  s.camera_given = false;
  s.background_given = false;
  apply_look(s, {});
  Scene scene(s);
  const Image img = Tracer(scene, 0).render(scene.camera(), 96, 64);
  float peak = 0.0f;
  for (const glm::vec3& p : img.pixels()) peak = std::max({peak, p.x, p.y, p.z});
  EXPECT_LE(peak, 1.0f);
  EXPECT_GT(peak, 0.8f);  // and not dim: the exposure uses the range
}

// Every corner of the bounding box projects inside the image, in front, and the box's
// image fills the image on one side but for the margin, centred on the other.
void expect_box_framed(const Bounds& b, UpAxis up, ViewPreset view, int w, int h) {
  const Camera c = frame_view(b, up, view, static_cast<float>(w) / static_cast<float>(h));
  const CameraRays rays(c, w, h);
  glm::vec2 lo(1e30f), hi(-1e30f);
  for (int k = 0; k < 8; ++k) {
    const glm::vec3 p(k & 1 ? b.hi.x : b.lo.x, k & 2 ? b.hi.y : b.lo.y, k & 4 ? b.hi.z : b.lo.z);
    const glm::vec3 px = rays.project(p);
    ASSERT_GT(px.z, 0.0f);
    ASSERT_TRUE(px.x >= 0.0f && px.x <= static_cast<float>(w) && px.y >= 0.0f && px.y <= static_cast<float>(h))
        << "view " << static_cast<int>(view) << " up " << static_cast<int>(up) << " " << w << "x" << h
        << ": corner " << k << " at pixel " << px.x << "," << px.y;
    lo = glm::min(lo, glm::vec2(px));
    hi = glm::max(hi, glm::vec2(px));
  }
  const glm::vec2 size(static_cast<float>(w), static_cast<float>(h)), span = (hi - lo) / size;
  const std::string what = "view " + std::to_string(static_cast<int>(view)) + " " + std::to_string(w) + "x" +
                           std::to_string(h);
  EXPECT_GT(std::max(span.x, span.y), 0.9f / kFramingMargin) << what;  // tight on one side
  const glm::vec2 off = (0.5f * (lo + hi) - 0.5f * size) / size;
  EXPECT_LT(std::max(std::abs(off.x), std::abs(off.y)), 0.02f) << what;  // centred
}

TEST(Look, FramingFitsTheBoundingBoxTightlyAndCentred) {
  const Bounds b = bare_model({3, -1, 10}, {9, 2, 11}).bounds();  // off the origin, flat
  for (UpAxis up : {UpAxis::Y, UpAxis::Z})
    for (ViewPreset v : {ViewPreset::Front, ViewPreset::Back, ViewPreset::Left, ViewPreset::Right, ViewPreset::Top,
                         ViewPreset::Iso})
      for (auto [w, h] : {std::pair{160, 90}, std::pair{90, 160}}) expect_box_framed(b, up, v, w, h);
}

TEST(Look, TheThreeQuarterViewIsAboveAndToTheFrontRight) {
  const Bounds b = bare_model({-1, -1, -1}, {1, 1, 1}).bounds();
  for (UpAxis up : {UpAxis::Y, UpAxis::Z}) {
    const glm::vec3 u = up == UpAxis::Y ? glm::vec3(0, 1, 0) : glm::vec3(0, 0, 1);
    const glm::vec3 front = up == UpAxis::Y ? glm::vec3(0, 0, 1) : glm::vec3(0, -1, 0);
    const Camera c = frame_view(b, up, ViewPreset::Iso, 16.0f / 9.0f);
    const glm::vec3 from = glm::normalize(c.eye - c.target);
    EXPECT_NEAR(glm::degrees(std::asin(glm::dot(from, u))), kIsoElevationDeg, 1e-3);
    const glm::vec3 flat = glm::normalize(from - glm::dot(from, u) * u);
    EXPECT_NEAR(glm::degrees(std::acos(glm::dot(flat, front))), kIsoAzimuthDeg, 1e-3);
    EXPECT_GT(flat.x, 0.0f);  // to the right (+X) of the front
    EXPECT_EQ(c.up, u);
  }
}

TEST(Sampling, ThePatternStartsAtTheCentreAndIsStratified) {
  EXPECT_EQ(sample_offset(0), glm::vec2(0.5f, 0.5f));
  for (int grid : {2, 4, 8}) {
    std::set<std::pair<int, int>> cells;
    for (int k = 0; k < grid * grid; ++k) {
      const glm::vec2 s = sample_offset(static_cast<std::uint32_t>(k));
      ASSERT_TRUE(s.x >= 0.0f && s.x < 1.0f && s.y >= 0.0f && s.y < 1.0f);
      cells.insert({static_cast<int>(s.x * static_cast<float>(grid)), static_cast<int>(s.y * static_cast<float>(grid))});
    }
    EXPECT_EQ(cells.size(), static_cast<std::size_t>(grid * grid)) << grid << "x" << grid;
  }
}

TEST(Sampling, OneSampleIsTheCentreRayAndManyAreTheSameForAnyThreadCount) {
  Scene scene(stress_scene());
  const Tracer tracer(scene, 3);
  EXPECT_EQ(max_abs_diff(tracer.render_spp(scene.camera(), kLookW, kLookH, 1),
                         tracer.render(scene.camera(), kLookW, kLookH)),
            0.0f);
  Image one, two;
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 1);
    one = tracer.render_spp(scene.camera(), kLookW, kLookH, 4);
  }
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 2);
    two = tracer.render_spp(scene.camera(), kLookW, kLookH, 4);
  }
  EXPECT_EQ(max_abs_diff(one, two), 0.0f);
  EXPECT_GT(max_abs_diff(one, tracer.render(scene.camera(), kLookW, kLookH)), 0.01f);  // edges did change
}

// Pass k of the refinement is the full trace of sample k; K passes are --spp K.
void expect_refinement_is_the_full_trace(RenderMode mode, float tolerance) {
  Scene scene(stress_scene());
  const Tracer tracer(scene, 3);
  Session session(scene, kLookW, kLookH, 3, mode);
  session.set_max_spp(4);
  FrameStats s = session.render();
  EXPECT_EQ(s.mode, mode);
  EXPECT_LE(max_abs_diff(session.image(), tracer.render(scene.camera(), kLookW, kLookH)), tolerance);
  Accumulation mean;
  mean.add(tracer.render(scene.camera(), kLookW, kLookH, nullptr, 0));
  for (int k = 1; k < 4; ++k) {
    s = session.render();
    ASSERT_EQ(s.mode, RenderMode::Refined);
    EXPECT_EQ(s.spp, k + 1);
    EXPECT_EQ(s.full_rays.primary, static_cast<std::uint64_t>(kLookW * kLookH));
    mean.add(tracer.render(scene.camera(), kLookW, kLookH, nullptr, static_cast<std::uint32_t>(k)));
    EXPECT_LE(max_abs_diff(session.image(), mean.mean()), tolerance) << "after pass " << k;
  }
  EXPECT_LE(max_abs_diff(session.image(), tracer.render_spp(scene.camera(), kLookW, kLookH, 4)), tolerance);
  // At the most samples: nothing more is traced, the image stays.
  s = session.render();
  EXPECT_TRUE(s.refined_fully);
  EXPECT_EQ(s.full_rays.total(), 0u);
  EXPECT_LE(max_abs_diff(session.image(), mean.mean()), tolerance);
}

TEST(Refinement, PassKIsTheFullTraceOfSampleK) {
  expect_refinement_is_the_full_trace(RenderMode::Full, 0.0f);
  expect_refinement_is_the_full_trace(RenderMode::Split, 1e-4f);
}

// With a frame budget (the window), a pass is traced a few tiles a frame, so that input is
// answered while the view refines: it counts once its last tile is in, and the passes give
// the same bits as passes traced whole.
TEST(Refinement, WithABudgetAPassIsTracedOverFramesToTheSameBits) {
  Scene scene(stress_scene());
  const Tracer tracer(scene, 3);
  Session session(scene, kLookW, kLookH, 3, RenderMode::Full);
  session.set_max_spp(3);
  ASSERT_TRUE(session.render().exact);  // the frame itself, before the budget
  session.set_frame_budget(0.01);        // far less than a tile takes: one tile a frame
  const std::size_t tiles = tile_count(kLookW, kLookH);
  ASSERT_GT(tiles, 1u);
  for (int pass = 1; pass < 3; ++pass) {
    std::uint64_t rays = 0;
    for (std::size_t t = 0; t < tiles; ++t) {
      const FrameStats s = session.render();
      ASSERT_EQ(s.mode, RenderMode::Refined);
      EXPECT_EQ(s.spp, t + 1 < tiles ? pass : pass + 1) << "pass " << pass << ", tile " << t;
      EXPECT_EQ(s.refine_tiles_left, tiles - t - 1);
      rays += s.full_rays.primary;
    }
    EXPECT_EQ(rays, static_cast<std::uint64_t>(kLookW * kLookH));
  }
  EXPECT_EQ(max_abs_diff(session.image(), tracer.render_spp(scene.camera(), kLookW, kLookH, 3)), 0.0f);
  EXPECT_TRUE(session.render().refined_fully);
}

TEST(Refinement, AnyChangeStartsOverFromOneSample) {
  Scene scene(stress_scene());
  const ObjectId probe = scene.desc().resolve("probe")[0];
  Session session(scene, kLookW, kLookH, 2, RenderMode::Split);
  session.set_max_spp(8);
  session.render();
  ASSERT_EQ(session.render().spp, 2);
  using Change = std::function<void()>;
  Camera moved = scene.camera();
  moved.eye.x += 0.1f;
  const std::vector<std::pair<const char*, Change>> changes = {
      {"select", [&] { session.select({probe}); }},
      {"translate", [&] { session.translate({probe}, {0.05f, 0, 0}); }},
      {"rotate", [&] { session.rotate({probe}, {0, 1, 0}, 10.0f, std::nullopt); }},
      {"camera", [&] { session.set_camera(moved); }},
  };
  for (const auto& [what, change] : changes) {
    change();
    const FrameStats s = session.render();
    EXPECT_NE(s.mode, RenderMode::Refined) << what;
    EXPECT_EQ(s.spp, 1) << what;
    EXPECT_EQ(session.render().spp, 2) << what << ": refining again";
  }
  // Setting what is already there is no change.
  session.set_camera(moved);
  session.select({probe});
  EXPECT_EQ(session.render().spp, 3);
}

TEST(Refinement, ExposureScalesTheImageShown) {
  Scene scene(stress_scene());
  Session session(scene, kLookW, kLookH, 1, RenderMode::Full);
  session.render();
  const Image plain = session.image();
  session.set_exposure(1.0f);
  const Image brighter = session.image();
  for (std::size_t i = 0; i < plain.pixels().size(); ++i) ASSERT_EQ(brighter.pixels()[i], 2.0f * plain.pixels()[i]);
}

// --------------------------------------------------------------------------------------
// As a user runs it.

using test::one_line;

TEST(CliLook, AStillSaysWhatItWroteInOneLine) {
  test::TempDir dir;
  const auto r =
      test::run_interact({"--headless", "--size", "32x18", "--spp", "4", "--out", dir.file("s.png")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(one_line(r.out)) << r.out;
  EXPECT_NE(r.out.find("wrote " + dir.file("s.png") + ": 32x18, 4 spp, depth 3"), std::string::npos) << r.out;
}

// An OBJ file says no up axis: the still's line says which was taken and how to turn it;
// the built-in scenes and glTF files (+Y by definition) get no such note.
TEST(CliLook, AStillOfAnObjSaysWhichUpAxisItTook) {
  test::TempDir dir;
  test::write_text(dir.file("tri.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  for (const char* up : {"y", "z"}) {
    const auto r = test::run_interact(
        {"--headless", "--scene", dir.file("tri.obj"), "--up", up, "--size", "32x18", "--spp", "1", "--out", dir.file("s.png")});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const std::string other = std::string(up) == "y" ? "z" : "y";
    EXPECT_NE(r.out.find(std::string("up ") + up + " (the file does not say; --up " + other + " turns it)"),
              std::string::npos)
        << r.out;
  }
  const auto gltf = test::run_interact({"--headless", "--size", "32x18", "--spp", "1", "--out", dir.file("s.png")});
  ASSERT_EQ(gltf.exit_code, 0) << gltf.err;
  EXPECT_EQ(gltf.out.find("the file does not say"), std::string::npos) << gltf.out;
}

TEST(CliLook, SppOfAStillIsTheMeanOfThePasses) {
  test::TempDir dir;
  const auto r = test::run_interact({"--scene", "stress", "--headless", "--size", "40x24", "--spp", "4",
                                     "--mode", "full", "--out", dir.file("s.exr")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  Scene scene(stress_scene());
  EXPECT_EQ(max_abs_diff(read_exr(dir.file("s.exr")), Tracer(scene, 3).render_spp(scene.camera(), 40, 24, 4)), 0.0f);
}

TEST(CliLook, AStillAtAnyDepthTheFullTracerServes) {
  test::TempDir dir;
  const auto r = test::run_interact(
      {"--headless", "--size", "24x16", "--depth", "8", "--spp", "1", "--out", dir.file("d.exr")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  Scene scene(demo_scene());
  EXPECT_EQ(max_abs_diff(read_exr(dir.file("d.exr")), Tracer(scene, 8).render(scene.camera(), 24, 16)), 0.0f);
}

TEST(CliLook, ScriptsWritePngFramesAndRefuseAnImageAsTheFolder) {
  test::TempDir dir;
  test::write_text(dir.file("s.json"), R"({"frames": [{}, {}]})");
  auto r = test::run_interact({"--headless", "--size", "24x16", "--script", dir.file("s.json"),
                               "--frame-format", "png", "--out", dir.file("o")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* f : {"/frame_0000.png", "/frame_0001.png"}) {
    const Image8 png = read_png(dir.file("o") + f);
    EXPECT_EQ(png.width, 24) << f;
  }
  const auto stats = nlohmann::json::parse(test::read_text(dir.file("o") + "/stats.json"))["frames"];
  EXPECT_EQ(stats[1]["mode"], "refined");  // the second frame rests: a second sample
  EXPECT_EQ(stats[1]["spp"], 2);

  r = test::run_interact(
      {"--headless", "--size", "24x16", "--script", dir.file("s.json"), "--out", dir.file("x.png")});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(one_line(r.err)) << r.err;
  EXPECT_NE(r.err.find("names a folder"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.file("x.png")));
}

TEST(CliLook, BadLookOptionsAreOneLine) {
  test::TempDir dir;
  const std::vector<std::vector<std::string>> bad = {
      {"--lights", "sun"},        {"--up", "x"},           {"--camera", "sideways"}, {"--camera", "eye=1,2"},
      {"--camera", "fov=200"},    {"--camera"},            {"--camera", "zoom=2"},   {"--spp", "0"},
      {"--exposure", "bright"},   {"--frame-format", "jpg"}, {"--camera", "eye=0,0,0", "target=0,0,0"}};
  for (auto args : bad) {
    args.insert(args.end(), {"--headless", "--size", "8x8", "--out", dir.file("b.png")});
    const auto r = test::run_interact(args);
    EXPECT_EQ(r.exit_code, 1) << args[0];
    EXPECT_TRUE(one_line(r.err)) << args[0] << ": " << r.err;
  }
}

TEST(CliLook, Gltf1IsRefusedInOneLine) {
  test::TempDir dir;
  test::write_text(dir.file("old.gltf"), R"({"asset": {"version": "1.0"}, "scene": "defaultScene", "scenes": {}})");
  test::write_text(dir.file("num.gltf"), R"({"asset": {"version": 1}, "scenes": [], "nodes": []})");
  for (const char* f : {"old.gltf", "num.gltf"}) {
    const auto r = test::run_interact(
        {"--scene", dir.file(f), "--headless", "--size", "8x8", "--out", dir.file("x.png")});
    EXPECT_EQ(r.exit_code, 1) << f;
    EXPECT_TRUE(one_line(r.err)) << r.err;
    EXPECT_NE(r.err.find("glTF 1.0, which is not supported: splitray reads glTF 2.0"), std::string::npos) << r.err;
  }
}

TEST(CliLook, AnObjWithoutLightsIsLitFramedAndOnTheSky) {
  // A real file as a user has one: Z-up, no lights, no camera.
  test::TempDir dir;
  test::write_text(dir.file("slab.obj"),
                   "v 0 0 0\nv 4 0 0\nv 4 2 0\nv 0 2 0\nv 0 0 3\nv 4 0 3\nv 4 2 3\nv 0 2 3\n"
                   "f 1 2 3 4\nf 5 8 7 6\nf 1 5 6 2\nf 2 6 7 3\nf 3 7 8 4\nf 4 8 5 1\n");
  const auto r = test::run_interact({"--scene", dir.file("slab.obj"), "--up", "z", "--headless", "--size",
                                     "64x36", "--spp", "1", "--ground", "off", "--out", dir.file("o.exr")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("lights rig"), std::string::npos) << r.out;
  const Image img = read_exr(dir.file("o.exr"));
  // The corners see the sky (lighter above than below), the centre the lit model.
  const glm::vec3 top = img.at(0, 0), bottom = img.at(0, 35), centre = img.at(32, 18);
  EXPECT_GT(top.x, bottom.x);
  EXPECT_GT(bottom.x, 0.05f);
  EXPECT_GT(centre.x, 0.2f);
  EXPECT_NE(centre, top);

  // By default it stands on a ground: the lower corner sees the lit ground, not the sky,
  // and the view is framed the same.
  const auto g = test::run_interact({"--scene", dir.file("slab.obj"), "--up", "z", "--headless", "--size", "64x36",
                                     "--spp", "1", "--out", dir.file("g.exr")});
  ASSERT_EQ(g.exit_code, 0) << g.err;
  const Image grounded = read_exr(dir.file("g.exr"));
  EXPECT_NE(grounded.at(0, 35), bottom);
  EXPECT_GT(grounded.at(0, 35).x, bottom.x);
  EXPECT_EQ(grounded.at(32, 18), centre);
}

// A ground exactly where the defaults say: under a model whose file sets no background,
// unless --ground off; under any scene with --ground on. It lies at the model's lowest
// point along the up axis, faces up, and framing ignores it.
TEST(Look, AGroundExactlyWhereTheDefaultsSay) {
  for (UpAxis up : {UpAxis::Y, UpAxis::Z}) {
    SceneDesc bare = bare_model({-1, 0.5f, -2}, {1, 1, 2});
    SceneDesc without = bare;
    apply_look(bare, {.up = up});
    apply_look(without, {.up = up, .ground = GroundMode::Off});
    ASSERT_EQ(bare.objects.size(), 2u);
    EXPECT_EQ(without.objects.size(), 1u);
    const ObjectDesc& ground = bare.objects.back();
    EXPECT_TRUE(ground.ground);
    EXPECT_EQ(ground.name, "ground");
    const int axis = up == UpAxis::Z ? 2 : 1;
    const Bounds model = bare.objects[0].world_bounds(), under = ground.world_bounds();
    EXPECT_LT(under.hi[axis], model.lo[axis]);
    EXPECT_GT(under.hi[axis], model.lo[axis] - 0.01f);
    EXPECT_LT(under.lo[(axis + 1) % 3], model.lo[(axis + 1) % 3]);  // wider than the model
    EXPECT_GT(under.hi[(axis + 2) % 3], model.hi[(axis + 2) % 3]);
    // Facing up: its triangles' normals along +up.
    const Mesh& m = ground.mesh;
    const glm::vec3 n = glm::cross(m.positions[m.indices[1]] - m.positions[m.indices[0]],
                                   m.positions[m.indices[2]] - m.positions[m.indices[0]]);
    EXPECT_GT(n[axis], 0.0f);
    EXPECT_EQ(bare.camera.eye, without.camera.eye);  // framed on the model alone
    EXPECT_EQ(bare.model_bounds().lo, without.bounds().lo);
  }
  // The built-in scenes set their background (the demo has its floor): no ground, unless on.
  SceneDesc demo = demo_scene();
  const std::size_t n = demo.objects.size();
  apply_look(demo, {});
  EXPECT_EQ(demo.objects.size(), n);
  apply_look(demo, {.ground = GroundMode::On});
  EXPECT_EQ(demo.objects.size(), n + 1);
  EXPECT_TRUE(demo.objects.back().ground);
}

}  // namespace
}  // namespace splitray
