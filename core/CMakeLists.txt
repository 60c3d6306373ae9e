# splitray_core: scenes, loaders, shading, the full tracer, images. No sockets, no windows.
add_library(splitray_core
  atomic_file.cpp
  camera.cpp
  camera_motion.cpp
  coarse_trace.cpp
  error.cpp
  gltf_accessors.cpp
  gltf_draco.cpp
  gltf_json.cpp
  gltf_materials.cpp
  gltf_meshopt.cpp
  gltf_loader.cpp
  gltf_writer.cpp
  image.cpp
  gbuffer.cpp
  obj_loader.cpp
  precompute.cpp
  row_bands.cpp
  split_update.cpp
  warp.cpp
  query.cpp
  scene.cpp
  scene_builders.cpp
  names.cpp
  scene_desc.cpp
  scene_look.cpp
  scene_io.cpp
  shading.cpp
  texture.cpp
  tracer.cpp
)
target_include_directories(splitray_core PUBLIC ${PROJECT_SOURCE_DIR})
# glm and TBB appear in the public headers; Embree appears there only as opaque handles.
target_link_libraries(splitray_core
  PUBLIC glm::glm TBB::tbb embree
  PRIVATE OpenEXR::OpenEXR PNG::PNG PkgConfig::stb TinyGLTF::TinyGLTF tinyobjloader::tinyobjloader
          nlohmann_json::nlohmann_json
          # After tinygltf: Debian's libdraco.so exports a tinygltf of its own (another
          # version), which must not take the place of libtinygltf's symbols.
          draco::draco meshoptimizer::meshoptimizer)
