# interact_node: the library holds everything testable (options, scripts, the interaction
# loop, the window's controls); main.cpp only parses and runs.
find_package(glfw3 REQUIRED)
find_package(OpenGL REQUIRED)
find_package(PkgConfig REQUIRED)
# Dear ImGui with its GLFW and OpenGL 2 backends, as Debian builds it (needs stb).
pkg_check_modules(IMGUI REQUIRED IMPORTED_TARGET imgui)
add_library(splitray_interact interact_app.cpp controls.cpp display.cpp frame_budget.cpp gl_window.cpp input_script.cpp memory_budget.cpp timeline.cpp
  options.cpp remote.cpp script.cpp script_report.cpp session.cpp setup.cpp stop_signal.cpp swap_barrier.cpp tracker.cpp
  wall.cpp wall_app.cpp wall_view.cpp wall_window.cpp window.cpp)
target_include_directories(splitray_interact PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(splitray_interact PUBLIC splitray_core splitray_protocol
  PRIVATE splitray_cli nlohmann_json::nlohmann_json glfw OpenGL::GL PkgConfig::IMGUI)

add_executable(interact_node main.cpp)
target_link_libraries(interact_node PRIVATE splitray_interact)
