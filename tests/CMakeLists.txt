find_package(GTest REQUIRED)
include(GoogleTest)

# One test binary for the libraries; each TEST is its own ctest entry.
file(GLOB test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
add_executable(splitray_tests ${test_sources} test_util.cpp)
target_link_libraries(splitray_tests PRIVATE splitray_core splitray_interact nlohmann_json::nlohmann_json GTest::gtest GTest::gtest_main)
target_compile_definitions(splitray_tests PRIVATE
  SPLITRAY_SCENES_DIR="${SPLITRAY_SCENES_DIR}"
  SPLITRAY_INTERACT_NODE="$<TARGET_FILE:interact_node>")
add_dependencies(splitray_tests interact_node)
gtest_discover_tests(splitray_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
