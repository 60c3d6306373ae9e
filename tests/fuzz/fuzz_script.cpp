// interact_node's headless scripts (interact_node/script.h), resolved against the demo
// scene: parse_script() returns frames or throws splitray::Error.
#include <cstddef>
#include <cstdint>
#include <string>

#include "core/error.h"
#include "core/scene_builders.h"
#include "interact_node/script.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const splitray::SceneDesc scene = splitray::demo_scene();
  try {
    splitray::parse_script(std::string(reinterpret_cast<const char*>(data), size), "fuzz.json", scene,
                           scene.camera);
  } catch (const splitray::Error&) {
    // A clean refusal. Any other exception escapes and is reported as a crash.
  }
  return 0;
}
