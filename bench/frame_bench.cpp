// frame_bench: the paper's interaction path against the full trace on one scene. Each
// frame moves O a little, renders it both ways and compares. Prints one JSON object.
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <glm/gtc/matrix_transform.hpp>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include "bench/bench_common.h"
#include "core/error.h"
#include "core/precompute.h"
#include "core/query.h"
#include "core/scene_builders.h"
#include "core/split_update.h"

namespace {

const char* kAbout =
    "The split path (precompute R once, then per frame: move O a little, trace O, update R's stored rays, "
    "composite) against a full trace of the same frame, and against the method's limit: the full tracer "
    "over just the pixels the split frame changed (O's, and R's whose stored rays O cuts), the same rays "
    "(limit_ms; efficiency = limit_ms / interact_ms). Prints one JSON object with medians over the "
    "frames. --r-triangles T uses the demo with its glass ball tessellated to about T triangles (a heavy "
    "R); --textured gives the demo's floor, body and door a checker texture (base colour and emission) "
    "and vertex colours; --split-only renders the split path alone (for a profiler: no full traces, no "
    "comparison). Defaults: demo, door, 1280x720, D=1, 10.";

// The full trace of just `pixels` (y * width + x), the same rays as a whole render's,
// pixels in parallel in runs of a tile's size: the least a frame that changes them costs.
void trace_pixels(const splitray::Tracer& full, const splitray::Camera& camera, splitray::Image& image,
                  const std::vector<std::uint32_t>& pixels) {
  using namespace splitray;
  const CameraRays rays(camera, image.width(), image.height());
  const glm::vec2 sub = sample_offset(0);
  tbb::enumerable_thread_specific<RayCounts> counts;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, pixels.size(), kTileSize * kTileSize),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      RayCounts& c = counts.local();
                      for (std::size_t i = r.begin(); i < r.end(); ++i) {
                        const int x = static_cast<int>(pixels[i] % image.width());
                        const int y = static_cast<int>(pixels[i] / image.width());
                        const Ray ray = rays.primary(x, y, sub);
                        image.at(x, y) = full.shade(ray, intersect(full.set().handle(), ray), 0, c);
                      }
                    });
}

std::string rays_json(const splitray::RayCounts& c) {
  char buf[200];
  std::snprintf(buf, sizeof buf, "{\"primary\": %llu, \"reflected\": %llu, \"refracted\": %llu, \"shadow\": %llu}",
                static_cast<unsigned long long>(c.primary), static_cast<unsigned long long>(c.reflected),
                static_cast<unsigned long long>(c.refracted), static_cast<unsigned long long>(c.shadow));
  return buf;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace splitray;
  using namespace splitray::bench;
  std::string object = "door";
  int r_triangles = 0;
  bool textured = false, split_only = false;
  try {
    Options opt{.frames = 10};
    CLI::App app{kAbout, "frame_bench"};
    add_common_options(app, opt);
    app.add_option("--object", object, "O: an object or group of the scene")->type_name("NAME");
    app.add_option("--r-triangles", r_triangles,
                   "the demo with its glass ball tessellated to about T triangles (a heavy R; 0: off)")
        ->type_name("T")
        ->check(CLI::Range(0, 1 << 26));
    app.add_flag("--textured", textured,
                 "give the demo's floor, body and door a checker texture (base colour and emission), a normal map "
                 "and vertex colours");
    app.add_flag("--split-only", split_only, "render the split path alone (for a profiler: no full traces)");
    if (!parse(app, argc, argv)) return 0;
    const std::string& scene_name = opt.scene;
    const int width = opt.width, height = opt.height, depth = opt.depth, frames = opt.frames;

    SceneDesc desc = r_triangles > 0 ? demo_scene_heavy(r_triangles) : load_scene(scene_name);
    // The demo's floor and car paint textured: what textures cost.
    if (textured) add_checker_textures(desc, {"floor", "body", "door"});
    Scene scene(std::move(desc));
    const std::vector<ObjectId> o = scene.desc().resolve(object);
    std::size_t triangles = 0, o_triangles = 0;
    for (ObjectId id = 0; id < scene.object_count(); ++id) triangles += scene.object(id).mesh.triangle_count();
    for (ObjectId id : o) o_triangles += scene.object(id).mesh.triangle_count();
    const Camera camera = scene.camera();
    const Tracer full(scene, depth);

    std::vector<double> precompute_ms;
    RayCounts precompute_rays;
    // As a session does when the camera stops again: the new G-buffer and frame take
    // over the old ones' memory.
    std::shared_ptr<GBuffer> g = precompute(scene, camera, width, height, depth, o);
    SplitFrame frame(scene, g);
    for (int i = 0; i < 3; ++i) {
      precompute_rays = {};
      frame.detach();
      const auto t0 = Clock::now();
      g = precompute(scene, camera, width, height, depth, o, &precompute_rays, std::move(g));
      frame.reset(g);
      precompute_ms.push_back(ms_since(t0));
    }

    std::vector<glm::mat4> start;
    for (ObjectId id : o) start.push_back(scene.transform(id));
    const float step = 0.004f * glm::length(scene.desc().bounds().extent());
    std::vector<double> full_ms, interact_ms, coverage, limit_ms, changed;
    Image reference(width, height), masked(width, height);
    float max_diff = 0.0f, limit_diff = 0.0f;
    std::vector<std::uint32_t> pixels;
    RayCounts full_rays;
    UpdateStats split;
    for (int f = 0; f < frames; ++f) {
      // A small circle about where O started, so that it keeps covering what it covered.
      const float a = 0.7f * static_cast<float>(f);
      const glm::mat4 move = glm::translate(glm::mat4(1.0f), step * glm::vec3(std::cos(a), 0.0f, std::sin(a)));
      for (std::size_t i = 0; i < o.size(); ++i) scene.set_transform(o[i], move * start[i]);

      auto t0 = Clock::now();
      split = frame.update();
      interact_ms.push_back(ms_since(t0));
      coverage.push_back(static_cast<double>(split.o_pixels) / static_cast<double>(g->pixels()));
      if (split_only) continue;

      full_rays = {};
      t0 = Clock::now();
      full.render(camera, reference, &full_rays);
      full_ms.push_back(ms_since(t0));
      max_diff = std::max(max_diff, max_abs_diff(frame.image(), reference));

      // The limit: the pixels this frame changed, traced fully; they must come out as the
      // split frame has them (the same rays).
      pixels.clear();
      const auto& classes = frame.classes();
      for (std::size_t p = 0; p < classes.size(); ++p)
        if (classes[p] != PixelClass::Reused) pixels.push_back(static_cast<std::uint32_t>(p));
      changed.push_back(static_cast<double>(pixels.size()) / static_cast<double>(g->pixels()));
      t0 = Clock::now();
      trace_pixels(full, camera, masked, pixels);
      limit_ms.push_back(ms_since(t0));
      for (std::uint32_t p : pixels)
        limit_diff = std::max(limit_diff, glm::length(masked.pixels()[p] - frame.image().pixels()[p]));
    }

    const double full_median = median(full_ms), interact_median = median(interact_ms);
    const double limit_median = median(limit_ms);
    std::printf(
        "{\n  \"benchmark\": \"frame_bench\",\n  \"scene\": \"%s\",\n  \"textured\": %s,\n  \"object\": \"%s\",\n"
        "  \"width\": %d,\n"
        "  \"height\": %d,\n  \"depth\": %d,\n  \"frames\": %d,\n  \"triangles\": %zu,\n  \"o_triangles\": %zu,\n"
        "  \"full_ms\": %.3f,\n  \"precompute_ms\": %.3f,\n  \"interact_ms\": %.3f,\n  \"speedup\": %.2f,\n"
        "  \"interact_hz\": %.1f,\n  \"precompute_over_full\": %.3f,\n  \"o_coverage\": %.4f,\n"
        "  \"max_abs_diff\": %.3g,\n  \"limit_ms\": %.3f,\n  \"efficiency\": %.3f,\n"
        "  \"changed_fraction\": %.4f,\n  \"limit_max_diff\": %.3g,\n  \"bytes_per_pixel\": %.2f,\n"
        "  \"rays_full\": %s,\n  \"rays_precompute\": %s,\n  \"rays_split_o_tests\": %s,\n"
        "  \"rays_split_retraced\": %s,\n  \"split_rebuilt_hits\": %llu,\n  \"split_updated_pixels\": %llu,\n"
        "  \"split_tested_pixels\": %llu,\n  \"split_tiles_tested\": %llu,\n  \"tiles\": %zu\n}\n",
        r_triangles > 0 ? "demo-heavy" : scene_name.c_str(), textured ? "true" : "false", object.c_str(), width, height, depth, frames, triangles,
        o_triangles, full_median, median(precompute_ms), interact_median, full_median / interact_median,
        1000.0 / interact_median, median(precompute_ms) / full_median, median(coverage), max_diff, limit_median,
        limit_median / interact_median, median(changed), limit_diff, g->bytes_per_pixel(), rays_json(full_rays).c_str(), rays_json(precompute_rays).c_str(),
        rays_json(split.o_tests).c_str(), rays_json(split.retraced).c_str(),
        static_cast<unsigned long long>(split.rebuilt), static_cast<unsigned long long>(split.updated_pixels),
        static_cast<unsigned long long>(split.tested_pixels), static_cast<unsigned long long>(split.tiles_tested),
        g->tiles());
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "frame_bench: " << e.what() << '\n';
    return 1;
  }
}
