// trace_bench: the full tracer's frame time and ray throughput on a scene, and the same
// rays traced bare by Embree (no shading, no bookkeeping) in the same run. Prints JSON.
#include <cstdio>
#include <vector>

#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include "bench/bench_common.h"
#include "core/error.h"
#include "core/scene_builders.h"
#include "core/tracer.h"

namespace {

const char* kAbout =
    "Full-trace frame time (median over N frames) and rays/s, against the same rays traced bare by Embree "
    "(single-ray queries, as the tracer's). Prints one JSON object. Defaults: demo, 1280x720, D=1, 5 "
    "frames.";

}  // namespace

int main(int argc, char** argv) {
  using namespace splitray;
  using namespace splitray::bench;
  try {
    Options opt;
    CLI::App app{kAbout, "trace_bench"};
    add_common_options(app, opt);
    std::uint32_t sample = 0;
    app.add_option("--sample", sample,
                   "the sub-pixel sample traced: 0, the pixel centre, asks its primary rays alone as the split path "
                   "does; the refinement passes' samples 1 and up ask them in packets")
        ->capture_default_str();
    if (!parse(app, argc, argv)) return 0;
    const std::string& scene_name = opt.scene;
    const int width = opt.width, height = opt.height, depth = opt.depth, frames = opt.frames;

    Scene scene(load_scene(scene_name));
    Tracer tracer(scene, depth);

    // The rays of one frame, recorded single-threaded (same pixels as any parallel run).
    RayLog log;
    RayCounts counts;
    {
      tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
      tracer.set_ray_log(&log);
      tracer.render(scene.camera(), width, height, &counts, sample);
      tracer.set_ray_log(nullptr);
    }

    std::vector<double> full_ms;
    Image frame(width, height);
    tracer.render(scene.camera(), frame, nullptr, sample);  // warm-up
    for (int f = 0; f < frames; ++f) {
      auto t0 = Clock::now();
      tracer.render(scene.camera(), frame, nullptr, sample);
      full_ms.push_back(ms_since(t0));
    }

    // The same rays, bare: one single-ray Embree query each, no shading, in parallel chunks.
    RTCScene handle = scene.all().handle();
    std::vector<double> bare_ms;
    std::vector<unsigned char> sink(log.intersect.size() + log.occluded.size());
    for (int f = 0; f < frames + 1; ++f) {
      auto t0 = Clock::now();
      tbb::parallel_for(tbb::blocked_range<std::size_t>(0, log.intersect.size(), 256), [&](const auto& r) {
        for (std::size_t i = r.begin(); i != r.end(); ++i) sink[i] = intersect(handle, log.intersect[i]).has_value();
      });
      tbb::parallel_for(tbb::blocked_range<std::size_t>(0, log.occluded.size(), 256), [&](const auto& r) {
        for (std::size_t i = r.begin(); i != r.end(); ++i)
          sink[log.intersect.size() + i] = occluded(handle, log.occluded[i]);
      });
      if (f > 0) bare_ms.push_back(ms_since(t0));  // the first pass warms up
    }

    const double full = median(full_ms), bare = median(bare_ms);
    const double rays = static_cast<double>(counts.total());
    std::printf(
        "{\n  \"benchmark\": \"trace_bench\",\n  \"scene\": \"%s\",\n  \"width\": %d,\n  \"height\": %d,\n"
        "  \"depth\": %d,\n  \"sample\": %u,\n  \"frames\": %d,\n  \"threads\": %d,\n  \"triangles\": %zu,\n"
        "  \"full_ms\": %.3f,\n  \"rays\": {\"primary\": %llu, \"reflected\": %llu, \"refracted\": %llu, "
        "\"shadow\": %llu, \"total\": %llu},\n"
        "  \"full_mrays_per_s\": %.3f,\n  \"bare_embree_ms\": %.3f,\n  \"bare_embree_mrays_per_s\": %.3f,\n"
        "  \"full_over_bare_throughput\": %.3f\n}\n",
        scene_name.c_str(), width, height, depth, sample, frames,
        static_cast<int>(tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism)),
        [&] {
          std::size_t t = 0;
          for (const auto& o : scene.desc().objects) t += o.mesh.triangle_count();
          return t;
        }(),
        full, static_cast<unsigned long long>(counts.primary), static_cast<unsigned long long>(counts.reflected),
        static_cast<unsigned long long>(counts.refracted), static_cast<unsigned long long>(counts.shadow),
        static_cast<unsigned long long>(counts.total()), rays / full / 1e3, bare, rays / bare / 1e3, bare / full);
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "trace_bench: " << e.what() << '\n';
    return 1;
  }
}
