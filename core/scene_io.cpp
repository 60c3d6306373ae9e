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

std::filesystem::path referenced_file(const std::filesystem::path& folder, const std::string& name) {
  namespace fs = std::filesystem;
  const std::string quoted = "'" + name + "'";
  if (name.empty()) throw Error("an empty file name");
  if (fs::path(name).is_absolute()) throw Error(quoted + " is an absolute path; a scene's files lie in its folder");
  std::error_code ec;
  const fs::path base = fs::weakly_canonical(folder.empty() ? fs::path(".") : folder, ec);
  if (ec) throw Error(quoted + ": the scene's folder cannot be resolved (" + ec.message() + ")");
  const fs::path file = fs::weakly_canonical(base / name, ec);
  if (ec) throw Error(quoted + ": cannot be resolved (" + ec.message() + ")");
  if (std::mismatch(base.begin(), base.end(), file.begin(), file.end()).first != base.end())
    throw Error(quoted + " lies outside the scene's folder (" + base.string() + ")");
  const fs::file_status st = fs::status(file, ec);
  if (ec || !fs::exists(st)) throw Error(quoted + ": no such file");
  if (!fs::is_regular_file(st)) throw Error(quoted + " is not a regular file");
  return file;
}

std::vector<std::uint8_t> read_referenced_file(const std::filesystem::path& folder, const std::string& name) {
  const std::filesystem::path file = referenced_file(folder, name);
  std::error_code ec;
  const std::uintmax_t size = std::filesystem::file_size(file, ec);
  if (ec) throw Error("'" + name + "': cannot read its size (" + ec.message() + ")");
  if (size > kMaxReferencedFileBytes)
    throw Error("'" + name + "' is " + std::to_string(size >> 20) + " MiB, over the " +
                std::to_string(kMaxReferencedFileBytes >> 20) + " MiB a referenced file may have");
  std::ifstream in(file, std::ios::binary);
  std::vector<std::uint8_t> bytes(static_cast<std::size_t>(size));
  if (!in || !in.read(reinterpret_cast<char*>(bytes.data()), static_cast<std::streamsize>(bytes.size())))
    throw Error("'" + name + "': cannot be read");
  return bytes;
}

SceneDesc load_scene_file(const std::string& path) {
  // What the path is first: a directory or a FIFO is not a file of an unknown format.
  {
    namespace fs = std::filesystem;
    std::error_code ec;
    const fs::file_status st = fs::status(path, ec);
    if (st.type() == fs::file_type::not_found) throw Error(one_line(path + ": no such file"));
    if (fs::is_directory(st)) throw Error(one_line(path + ": a directory, not a scene file (.gltf, .glb or .obj)"));
    if (!ec && !fs::is_regular_file(st))
      throw Error(one_line(path + ": not a regular file (a FIFO, socket or device), not a scene file"));
  }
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
