#include "interact_app.h"

#include <cstdlib>
#include <iomanip>
#include <iostream>
#include <memory>

#include <tbb/global_control.h>

#include "error.h"
#include "scene.h"
#include "scene_builders.h"
#include "scene_io.h"
#include "tracer.h"

namespace splitray {

namespace {

void list_objects(const SceneDesc& scene, std::ostream& out) {
  out << std::setprecision(6);
  auto vec = [&](const glm::vec3& v) { out << '[' << v.x << ' ' << v.y << ' ' << v.z << ']'; };
  for (std::size_t i = 0; i < scene.objects.size(); ++i) {
    const ObjectDesc& o = scene.objects[i];
    const Bounds b = o.world_bounds();
    out << o.name << " id=" << i << " triangles=" << o.mesh.triangle_count() << " bounds=";
    vec(b.lo);
    out << "..";
    vec(b.hi);
    out << '\n';
  }
  for (const Group& g : scene.groups) {
    out << "group " << g.name << ':';
    for (ObjectId id : g.objects) out << ' ' << scene.objects[id].name;
    out << '\n';
  }
}

bool have_display() {
  const char* x = std::getenv("DISPLAY");
  const char* w = std::getenv("WAYLAND_DISPLAY");
  return (x && *x) || (w && *w);
}

}  // namespace

int run_interact(const InteractOptions& o, std::ostream& out) {
  std::unique_ptr<tbb::global_control> threads;
  if (o.threads > 0)
    threads = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, o.threads);

  if (!o.headless && !o.list_objects && o.export_scene.empty()) {
    if (!have_display()) throw Error("no display found (DISPLAY is not set); run with --headless --out FILE");
    throw Error("the interactive window is not available yet; run with --headless --out FILE");
  }
  if (o.headless && o.out.empty()) throw Error("--headless needs --out FILE (.exr or .png)");

  SceneDesc desc = load_scene(o.scene);
  if (o.list_objects) {
    list_objects(desc, out);
    return 0;
  }
  if (!o.export_scene.empty()) {
    write_gltf(desc, o.export_scene);
    return 0;
  }

  Scene scene(std::move(desc));
  const Image image = Tracer(scene, o.depth).render(scene.camera(), o.width, o.height);
  write_image(o.out, image, o.exr_pixel);
  return 0;
}

}  // namespace splitray
