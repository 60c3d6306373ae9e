// Scene files in and out. Every failure throws splitray::Error with a message that names
// the file and what is wrong in it.
#pragma once

#include <string>

#include "core/scene_desc.h"

namespace splitray {

// By extension: .gltf / .glb (glTF 2.0) or .obj (Wavefront OBJ with its MTL).
SceneDesc load_scene_file(const std::string& path);
SceneDesc load_gltf(const std::string& path);
SceneDesc load_obj(const std::string& path);

// Throws Error unless `path` ends in .gltf (the one format write_gltf writes): what a
// command line checks before any work.
void check_gltf_path(const std::string& path);
// Writes a .gltf with its buffer embedded, readable by load_gltf (and other viewers),
// whole or not at all (atomic_file.h).
void write_gltf(const SceneDesc& scene, const std::string& path);

}  // namespace splitray
