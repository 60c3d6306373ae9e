cmake_minimum_required(VERSION 3.25)
project(splitray VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

# Sanitizers are chosen by preset (asan, tsan); they apply to every target.
set(SPLITRAY_SANITIZE "" CACHE STRING "Sanitizers: empty, 'address;undefined' or 'thread'")
if(SPLITRAY_SANITIZE)
  list(JOIN SPLITRAY_SANITIZE "," _san)
  add_compile_options(-fsanitize=${_san} -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=${_san})
endif()
# Long fuzz runs (docs/reliability.md): everything instrumented for libFuzzer's coverage;
# tests/fuzz links its targets with libFuzzer itself. clang++ only.
option(SPLITRAY_LIBFUZZER "Build the fuzz targets as libFuzzer binaries" OFF)
if(SPLITRAY_LIBFUZZER)
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

add_compile_options(-Wall -Wextra -Wno-missing-field-initializers)
# The full trace, the split path and the warp are compared bit for bit: no a*b+c fused
# into one rounding, which a target with FMA (aarch64, -march=native) would do in one
# inlined copy of a function and not in another.
add_compile_options(-ffp-contract=off)

find_package(embree 3 REQUIRED)
find_package(TBB REQUIRED)
find_package(glm REQUIRED)
find_package(OpenEXR REQUIRED)
find_package(PNG REQUIRED)
find_package(TinyGLTF REQUIRED)
find_package(tinyobjloader REQUIRED)
find_package(nlohmann_json REQUIRED)
# Draco decodes KHR_draco_mesh_compression meshes (Debian's libdraco-dev).
find_package(draco REQUIRED)
# meshoptimizer decodes EXT_meshopt_compression buffer views (Debian's libmeshoptimizer-dev).
find_package(meshoptimizer REQUIRED)
# stb_image decodes textures (Debian's libstb-dev, through pkg-config).
find_package(PkgConfig REQUIRED)
pkg_check_modules(stb REQUIRED IMPORTED_TARGET stb)
# Global: flatc generates C++ in protocol/ and Python for the tests.
find_package(FlatBuffers REQUIRED GLOBAL)
# CLI11 parses every binary's command line (Debian's libcli11-dev, header-only).
find_package(CLI11 CONFIG REQUIRED)

# Where the shipped scenes live, for tests that read them.
set(SPLITRAY_SCENES_DIR "${CMAKE_CURRENT_SOURCE_DIR}/scenes")

add_subdirectory(core)
add_subdirectory(cli)
add_subdirectory(protocol)
add_subdirectory(precompute_node)
add_subdirectory(interact_node)

option(SPLITRAY_BUILD_TESTS "Build the tests" ON)
option(SPLITRAY_BUILD_BENCH "Build the benchmarks" ON)
if(SPLITRAY_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(SPLITRAY_BUILD_BENCH)
  add_subdirectory(bench)
endif()
