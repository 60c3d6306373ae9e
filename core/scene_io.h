// Scene files in and out. Every failure throws splitray::Error with a message that names
// the file and what is wrong in it.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "core/scene_desc.h"

namespace splitray {

// By extension: .gltf / .glb (glTF 2.0) or .obj (Wavefront OBJ with its MTL).
SceneDesc load_scene_file(const std::string& path);
SceneDesc load_gltf(const std::string& path);
SceneDesc load_obj(const std::string& path);

// A file a scene file names (an image, a buffer, a material library): `name` relative to
// the scene file's `folder`. It must lie in that folder or below it once `..` and symbolic
// links are resolved (an absolute name, `../secret.png` or a link that leads out is
// refused: what a scene shows does not depend on files outside it or on the folder a node
// was started in), and be a regular file (a FIFO, a device or a folder would hang or
// mislead the read). Throws Error naming `name` and the reason.
std::filesystem::path referenced_file(const std::filesystem::path& folder, const std::string& name);
// The largest referenced file read: bigger ones are refused before they are read.
constexpr std::uintmax_t kMaxReferencedFileBytes = std::uintmax_t{1} << 30;
// referenced_file() read whole; Error where it is refused, over kMaxReferencedFileBytes
// or cannot be read.
std::vector<std::uint8_t> read_referenced_file(const std::filesystem::path& folder, const std::string& name);

// Throws Error unless `path` ends in .gltf (the one format write_gltf writes): what a
// command line checks before any work.
void check_gltf_path(const std::string& path);
// Writes a .gltf with its buffer embedded, readable by load_gltf (and other viewers),
// whole or not at all (atomic_file.h).
void write_gltf(const SceneDesc& scene, const std::string& path);

}  // namespace splitray
