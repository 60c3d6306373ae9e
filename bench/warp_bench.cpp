// warp_bench: depth-image warping of the demo's last exact frame to cameras turned and
// moved away from the precomputed one, against the full trace of each new camera: PSNR,
// hole fraction, pixels re-traced, and the warp's time. Prints one JSON object.
#include <cstdio>
#include <iostream>
#include <string>

#include <glm/gtc/matrix_transform.hpp>

#include "bench_common.h"
#include "precompute.h"
#include "scene_builders.h"
#include "split_update.h"
#include "warp.h"

namespace {

const char* kUsage = R"(usage: warp_bench [--scene PATH|demo] [--size WxH] [--depth D] [--frames N]
                  [--object NAME] [--budget FRACTION]
Warps the last exact frame to cameras turned 0.5, 1, 2 and 5 degrees and moved 1% and 5%
of the scene's size; compares each with the full trace. --budget is the fraction of the
pixels a frame may re-trace as holes (default 0.03). Prints one JSON object.
)";

}  // namespace

int main(int argc, char** argv) {
  using namespace splitray;
  using namespace splitray::bench;
  std::string object = "door";
  double budget = 0.03;
  try {
    const Options opt = parse_options(argc, argv, {}, [&](const std::string& a, const auto& next) {
      if (a == "--object")
        object = next();
      else if (a == "--budget")
        budget = std::stod(next());
      else
        return false;
      return true;
    });
    if (opt.help) {
      std::cout << kUsage;
      return 0;
    }
    Scene scene(load_scene(opt.scene));
    const Camera c0 = scene.camera();
    auto g = precompute(scene, c0, opt.width, opt.height, opt.depth, scene.desc().resolve(object));
    SplitFrame frame(scene, g);
    frame.update();
    const InstanceSet& o = scene.make_set(g->state.selection);
    Warper warper(scene, opt.depth, static_cast<std::size_t>(budget * static_cast<double>(g->pixels())));
    const Tracer full(scene, opt.depth);
    const float size = glm::length(scene.desc().bounds().extent());
    const glm::vec3 forward = glm::normalize(c0.target - c0.eye);
    const glm::vec3 right = glm::normalize(glm::cross(forward, c0.up));

    struct Motion {
      std::string name;
      Camera camera;
    };
    std::vector<Motion> motions;
    for (float deg : {0.5f, 1.0f, 2.0f, 5.0f}) {
      Camera c = c0;
      const glm::mat4 r = glm::rotate(glm::mat4(1.0f), glm::radians(deg), c0.up);
      c.target = c0.eye + glm::vec3(r * glm::vec4(c0.target - c0.eye, 0.0f));
      motions.push_back({"turn_" + std::to_string(deg).substr(0, 3) + "_deg", c});
    }
    for (float pct : {1.0f, 5.0f}) {
      Camera c = c0;
      c.eye += right * (pct / 100.0f * size);
      c.target += right * (pct / 100.0f * size);
      motions.push_back({"move_" + std::to_string(static_cast<int>(pct)) + "_pct", c});
    }

    Image warped(opt.width, opt.height), reference(opt.width, opt.height);
    std::string rows;
    for (const Motion& m : motions) {
      std::vector<double> ms;
      WarpStats st;
      for (int f = 0; f < opt.frames + 1; ++f) {
        const auto t0 = Clock::now();
        st = warper.warp(*g, frame.image(), frame.classes(), o, m.camera, warped);
        if (f > 0) ms.push_back(ms_since(t0));
      }
      full.render(m.camera, reference);
      const double n = static_cast<double>(g->pixels());
      char buf[512];
      std::snprintf(buf, sizeof buf,
                    "%s    {\"motion\": \"%s\", \"psnr_db\": %.2f, \"hole_fraction\": %.5f, \"retraced\": %llu, "
                    "\"filled\": %llu, \"cracks\": %llu, \"o_pixels\": %llu, \"warp_ms\": %.3f}",
                    rows.empty() ? "" : ",\n", m.name.c_str(), psnr(warped, reference),
                    static_cast<double>(st.holes) / n, static_cast<unsigned long long>(st.retraced),
                    static_cast<unsigned long long>(st.filled), static_cast<unsigned long long>(st.cracks),
                    static_cast<unsigned long long>(st.o_pixels), median(ms));
      rows += buf;
    }
    std::printf("{\n  \"benchmark\": \"warp_bench\",\n  \"width\": %d,\n  \"height\": %d,\n  \"depth\": %d,\n"
                "  \"object\": \"%s\",\n  \"budget_pixels\": %zu,\n  \"results\": [\n%s\n  ]\n}\n",
                opt.width, opt.height, opt.depth, object.c_str(), warper.budget(), rows.c_str());
    scene.release_set(o);
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "warp_bench: " << e.what() << '\n';
    return 1;
  }
}
