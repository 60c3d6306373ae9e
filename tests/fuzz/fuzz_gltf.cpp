// glTF 2.0 scenes (.gltf text or .glb binary: the loader tells them by their first bytes)
// through load_scene_file(): it returns a valid SceneDesc or throws splitray::Error.
#include <cstddef>
#include <cstdint>

#include "core/error.h"
#include "tests/fuzz/fuzz_files.h"
#include "core/scene_io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = splitray::fuzz::write_scratch("scene.gltf", data, size);
  try {
    splitray::load_scene_file(path);
  } catch (const splitray::Error&) {
    // A clean refusal. Any other exception escapes and is reported as a crash.
  }
  return 0;
}
