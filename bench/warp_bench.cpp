// warp_bench: depth-image warping of a scene's last exact frame to cameras turned, moved,
// zoomed and orbited away from the precomputed one, against the full trace of each new
// camera. For each case, the plain warp (the source's colours, holes over the budget
// filled, every frame warped: the warp as it was before re-shading, coarse holes and its
// rule) and the frame presented now (re-shaded
// warp, or the full trace where the rule refuses the warp): PSNR and time. Prints one JSON
// object.
#include <cmath>
#include <cstdio>
#include <iostream>
#include <string>

#include <glm/gtc/matrix_transform.hpp>

#include "bench/bench_common.h"
#include "core/precompute.h"
#include "core/scene_builders.h"
#include "core/split_update.h"
#include "core/warp.h"

namespace {

const char* kAbout =
    "Warps the last exact frame to cameras turned 0.5, 1, 2, 5, 10, 30 and 90 degrees, moved 1%, 5% and "
    "25% of the scene's size, with the field of view widened 5 degrees, and along an orbit (0.5 degrees a "
    "frame about the target) from a source 1, 4 and 16 frames old; compares each with the full trace. "
    "Without --scene: the demo and the mirror scene. --object names O (default: door in the demo, probe "
    "in the mirror scene); --budget is the fraction of the pixels a frame may re-trace as holes (default "
    "0.03). Each case also gives the re-shaded warp, never refused, with the holes over the budget filled "
    "instead of traced coarsely: what a progressive trace of the holes would show first.";

constexpr float kOrbitStepDeg = 0.5f;

// JSON has no infinity: an exact frame's PSNR is null.
std::string db(double v) {
  if (!std::isfinite(v)) return "null";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f", v);
  return buf;
}

struct Case {
  std::string name;
  splitray::Camera source, camera;
};

splitray::Camera turned(const splitray::Camera& c, float deg) {
  splitray::Camera out = c;
  const glm::mat4 r = glm::rotate(glm::mat4(1.0f), glm::radians(deg), c.up);
  out.target = c.eye + glm::vec3(r * glm::vec4(c.target - c.eye, 0.0f));
  return out;
}

// The eye turned `deg` about the vertical through the target.
splitray::Camera orbited(const splitray::Camera& c, float deg) {
  splitray::Camera out = c;
  const glm::mat4 r = glm::rotate(glm::mat4(1.0f), glm::radians(deg), c.up);
  out.eye = c.target + glm::vec3(r * glm::vec4(c.eye - c.target, 0.0f));
  return out;
}

std::string number(float v) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

std::vector<Case> cases(const splitray::Scene& scene) {
  using splitray::Camera;
  const Camera c0 = scene.camera();
  const float size = splitray::scene_size(scene);
  const glm::vec3 right = glm::normalize(glm::cross(glm::normalize(c0.target - c0.eye), c0.up));
  std::vector<Case> out;
  for (float deg : {0.5f, 1.0f, 2.0f, 5.0f, 10.0f, 30.0f, 90.0f})
    out.push_back({"turn_" + number(deg) + "_deg", c0, turned(c0, deg)});
  for (float pct : {1.0f, 5.0f, 25.0f}) {
    Camera c = c0;
    c.eye += right * (pct / 100.0f * size);
    c.target += right * (pct / 100.0f * size);
    out.push_back({"move_" + number(pct) + "_pct", c0, c});
  }
  Camera zoom = c0;
  zoom.fov_deg += 5.0f;
  out.push_back({"fov_plus_5_deg", c0, zoom});
  for (int k : {1, 4, 16})
    out.push_back({"orbit_source_" + std::to_string(k) + "_frames_old", orbited(c0, 10.0f),
                   orbited(c0, 10.0f + kOrbitStepDeg * static_cast<float>(k))});
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace splitray;
  using namespace splitray::bench;
  std::string object;
  double budget = 0.03;
  std::string only;
  try {
    Options opt;
    opt.scene.clear();  // both scenes
    CLI::App app{kAbout, "warp_bench"};
    add_common_options(app, opt);
    app.add_option("--object", object, "O (default: door in the demo, probe in the mirror scene)")->type_name("NAME");
    app.add_option("--budget", budget, "the fraction of a frame's pixels that holes may re-trace")
        ->type_name("FRACTION")
        ->check(CLI::Range(0.0, 1.0));
    app.add_option("--case", only, "run only the cases whose name contains TEXT (turn_1_deg, orbit, ...)")
        ->type_name("TEXT");
    if (!parse(app, argc, argv)) return 0;
    const std::vector<std::string> scenes =
        opt.scene.empty() ? std::vector<std::string>{"demo", "mirrors"} : std::vector<std::string>{opt.scene};
    std::string blocks;
    for (const std::string& name : scenes) {
      Scene scene(load_scene(name));
      const std::string o_name = !object.empty() ? object : name == "mirrors" ? "probe" : "door";
      const std::vector<ObjectId> selection = scene.desc().resolve(o_name);
      const auto budget_pixels = static_cast<std::size_t>(budget * opt.width * opt.height);
      Warper plain(scene, opt.depth, budget_pixels, {.reshade = false, .refuse = false, .coarse_holes = false});
      Warper warper(scene, opt.depth, budget_pixels);
      // The re-shade's rule before the prediction: every view-dependent pixel.
      Warper every(scene, opt.depth, budget_pixels, {.reshade_all = true});
      // What a progressive trace of the holes shows first: the budget's rays spread over
      // them, the rest filled (to compare with tracing them at a reduced resolution).
      Warper spread(scene, opt.depth, budget_pixels, {.refuse = false, .coarse_holes = false});
      const Tracer full(scene, opt.depth);
      Image warped(opt.width, opt.height), reference(opt.width, opt.height);
      const double n = static_cast<double>(opt.width) * opt.height;
      std::string rows;
      std::shared_ptr<GBuffer> g;
      std::unique_ptr<SplitFrame> frame;
      for (const Case& c : cases(scene)) {
        if (c.name.find(only) == std::string::npos) continue;
        if (!g || !(g->state.camera == c.source)) {
          frame.reset();
          g = precompute(scene, c.source, opt.width, opt.height, opt.depth, selection);
          frame = std::make_unique<SplitFrame>(scene, g);
          frame->update();
        }
        // Each timed over --frames runs after one to warm up; the median.
        auto timed = [&](auto&& run) {
          std::vector<double> ms;
          for (int f = 0; f < opt.frames + 1; ++f) {
            const auto t0 = Clock::now();
            run();
            if (f > 0) ms.push_back(ms_since(t0));
          }
          return median(ms);
        };
        RayCounts full_rays;
        full.render(c.camera, reference, &full_rays);  // its rays, counted once
        const double full_ms = timed([&] { full.render(c.camera, reference); });
        WarpStats before, after;
        const double before_ms =
            timed([&] { before = plain.warp(*g, frame->image(), frame->classes(), frame->o_set(), c.camera, warped); });
        const double before_db = psnr(warped, reference);
        const double after_warp_ms =
            timed([&] { after = warper.warp(*g, frame->image(), frame->classes(), frame->o_set(), c.camera, warped); });
        // Refused: the frame presented is the full trace, after the time the refusal took.
        const bool refused = after.refused != nullptr;
        const double after_db = refused ? std::numeric_limits<double>::infinity() : psnr(warped, reference);
        spread.warp(*g, frame->image(), frame->classes(), frame->o_set(), c.camera, warped);
        const double spread_db = psnr(warped, reference);
        WarpStats all;
        const double all_ms =
            timed([&] { all = every.warp(*g, frame->image(), frame->classes(), frame->o_set(), c.camera, warped); });
        const double all_db = all.refused ? std::numeric_limits<double>::infinity() : psnr(warped, reference);
        const double after_ms = after_warp_ms + (refused ? full_ms : 0.0);
        const std::uint64_t after_rays = after.rays.total() + (refused ? full_rays.total() : 0);
        const std::string reason = refused ? "\"" + std::string(after.refused) + "\"" : "null";
        auto count = [](std::uint64_t v) { return static_cast<unsigned long long>(v); };
        char buf[2048];
        std::snprintf(buf, sizeof buf,
                      "%s      {\"case\": \"%s\", \"turn_deg\": %.2f, \"move\": %.4f, \"fov_change_deg\": %.2f, "
                      "\"full_ms\": %.2f, \"full_rays\": %llu,\n       \"before\": {\"psnr_db\": %s, \"warp_ms\": %.2f, "
                      "\"hole_fraction\": %.5f, \"filled\": %llu},\n       \"after\": {\"presented\": \"%s\", "
                      "\"refused\": %s, \"psnr_db\": %s, \"ms\": %.2f, \"rays\": %llu, \"hole_fraction\": %.5f, "
                      "\"reshaded_fraction\": %.4f, \"rehit_missed\": %llu, \"shadows_traced\": %llu, "
                      "\"hole_scale\": %d, \"upsampled\": %llu, \"filled\": %llu},\n       "
                      "\"unrefused_holes_filled_psnr_db\": %s,\n       "
                      "\"reshade_all\": {\"psnr_db\": %s, \"ms\": %.2f, \"reshaded_fraction\": %.4f},\n       "
                      "\"stages_ms\": {\"splat\": %.2f, \"resolve\": %.2f, \"o\": %.2f, \"plan\": %.2f, "
                      "\"reshade\": %.2f, \"holes\": %.2f, \"finish\": %.2f}, \"reshade_candidates\": %llu, "
                      "\"reshade_scale\": %d}",
                      rows.empty() ? "" : ",\n", c.name.c_str(), after.distance.turn_deg, after.distance.move,
                      after.distance.fov_change_deg, full_ms, count(full_rays.total()), db(before_db).c_str(), before_ms,
                      static_cast<double>(before.holes) / n, count(before.filled), refused ? "full" : "warped",
                      reason.c_str(), db(after_db).c_str(), after_ms, count(after_rays),
                      static_cast<double>(after.holes) / n, static_cast<double>(after.reshaded) / n,
                      count(after.rehit_missed), count(after.shadows_traced), after.hole_scale, count(after.upsampled),
                      count(after.filled), db(spread_db).c_str(), db(all_db).c_str(), all_ms + (all.refused ? full_ms : 0.0),
                      static_cast<double>(all.reshaded) / n, after.splat_ms, after.resolve_ms, after.o_ms,
                      after.plan_ms, after.reshade_ms, after.holes_ms, after.finish_ms,
                      count(after.reshade_candidates), after.reshade_scale);
        rows += buf;
      }
      frame.reset();
      blocks += (blocks.empty() ? "" : ",\n") + std::string("    {\"scene\": \"") + name + "\", \"object\": \"" + o_name +
                "\", \"results\": [\n" + rows + "\n    ]}";
    }
    std::printf("{\n  \"benchmark\": \"warp_bench\",\n  \"width\": %d,\n  \"height\": %d,\n  \"depth\": %d,\n"
                "  \"budget\": %.4f,\n  \"scenes\": [\n%s\n  ]\n}\n",
                opt.width, opt.height, opt.depth, budget, blocks.c_str());
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "warp_bench: " << e.what() << '\n';
    return 1;
  }
}
