// Scene files in and out. Every failure throws splitray::Error with a message that names
// the file and what is wrong in it.
#pragma once

#include <string>

#include "scene_desc.h"

namespace splitray {

// By extension: .gltf / .glb (glTF 2.0) or .obj (Wavefront OBJ with its MTL).
SceneDesc load_scene_file(const std::string& path);
SceneDesc load_gltf(const std::string& path);
SceneDesc load_obj(const std::string& path);

// Writes a .gltf with its buffer embedded, readable by load_gltf (and other viewers).
void write_gltf(const SceneDesc& scene, const std::string& path);

}  // namespace splitray
