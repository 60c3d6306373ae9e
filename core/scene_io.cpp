// Scene files by extension. The loaders name the file in their errors; the checks of
// SceneDesc::validate() are named here.

#include "core/scene_io.h"

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <string>

#include "core/error.h"

namespace splitray {

SceneDesc load_scene_file(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::string lower = ext;
  std::transform(lower.begin(), lower.end(), lower.begin(), [](unsigned char c) { return std::tolower(c); });
  const bool gltf = lower == ".gltf" || lower == ".glb";
  const bool obj = lower == ".obj";
  if (!gltf && !obj)
    throw Error(one_line(path + ": unknown scene format '" + ext + "' (expected .gltf, .glb or .obj)"));

  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec) || !std::ifstream(path, std::ios::binary))
    throw Error(one_line(path + ": cannot open file"));

  SceneDesc scene = gltf ? load_gltf(path) : load_obj(path);
  try {
    scene.validate();
  } catch (const Error& e) {
    throw Error(one_line(path + ": " + e.what()));
  }
  return scene;
}

}  // namespace splitray
