// Wavefront OBJ with its MTL through load_scene_file(). One input holds both files: the
// OBJ, then, after a line "#MTL", the material library it may name as "scene.mtl".
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string_view>

#include "core/error.h"
#include "tests/fuzz/fuzz_files.h"
#include "core/scene_io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  constexpr std::string_view kSplit = "\n#MTL\n";
  const std::size_t at = text.find(kSplit);
  const std::size_t obj_size = at == std::string_view::npos ? size : at + 1;
  const std::string path = splitray::fuzz::write_scratch("scene.obj", data, obj_size);
  // Without a marker there is no library: the previous input's must not be found.
  const std::filesystem::path mtl = splitray::fuzz::scratch_dir() / "scene.mtl";
  if (at == std::string_view::npos)
    std::filesystem::remove(mtl);
  else
    splitray::fuzz::write_scratch("scene.mtl", data + at + kSplit.size(), size - at - kSplit.size());
  try {
    splitray::load_scene_file(path);
  } catch (const splitray::Error&) {
    // A clean refusal. Any other exception escapes and is reported as a crash.
  }
  return 0;
}
