find_package(GTest REQUIRED)
include(GoogleTest)

# The window tests run interact_node under a virtual X server; without one they skip.
find_program(SPLITRAY_XVFB_RUN xvfb-run)
if(NOT SPLITRAY_XVFB_RUN)
  set(SPLITRAY_XVFB_RUN "")
endif()

# One test binary for the libraries; each TEST is its own ctest entry.
file(GLOB test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
add_executable(splitray_tests ${test_sources} test_util.cpp)
target_link_libraries(splitray_tests PRIVATE splitray_core splitray_protocol splitray_interact splitray_precompute
  nlohmann_json::nlohmann_json meshoptimizer::meshoptimizer GTest::gtest GTest::gtest_main)
target_compile_definitions(splitray_tests PRIVATE
  SPLITRAY_SCENES_DIR="${SPLITRAY_SCENES_DIR}"
  SPLITRAY_INTERACT_NODE="$<TARGET_FILE:interact_node>"
  SPLITRAY_PRECOMPUTE_NODE="$<TARGET_FILE:precompute_node>"
  SPLITRAY_DELAY_PROXY="$<TARGET_FILE:delay_proxy>"
  SPLITRAY_XVFB_RUN="${SPLITRAY_XVFB_RUN}"
  SPLITRAY_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
  SPLITRAY_BINARY_DIR="${CMAKE_BINARY_DIR}")
add_dependencies(splitray_tests interact_node precompute_node delay_proxy)
# Compile time (CI builds the tests three times: release, asan, tsan). Most of a test
# file's time goes to generating code for the templates it uses (gtest, nlohmann/json, the
# std containers), so the files are compiled in batches (a unity build: those are then
# generated once a batch, not once a file), over a precompiled header of what most of
# them include. A test file's helpers therefore have names of their own; what files
# share is in test_util.h. SPLITRAY_UNITY_TESTS=OFF compiles each file alone.
option(SPLITRAY_UNITY_TESTS "Compile the test files in batches (a unity build)" ON)
set_target_properties(splitray_tests PROPERTIES UNITY_BUILD ${SPLITRAY_UNITY_TESTS} UNITY_BUILD_BATCH_SIZE 6)
target_precompile_headers(splitray_tests PRIVATE
  <gtest/gtest.h> <nlohmann/json.hpp> <glm/glm.hpp> <glm/gtc/matrix_transform.hpp>
  <algorithm> <chrono> <cmath> <cstdint> <cstdio> <cstring> <filesystem> <functional> <map> <memory>
  <optional> <random> <set> <string> <thread> <variant> <vector>)

# A TCP proxy that adds latency (the kernel has no netem), for the two-process tests.
add_executable(delay_proxy tools/delay_proxy.cpp)
# A client in Python from the schema alone: the protocol can be spoken from elsewhere.
set(python_out ${CMAKE_CURRENT_BINARY_DIR}/python)
add_custom_command(
  OUTPUT ${python_out}/splitray/wire/Message.py
  COMMAND flatbuffers::flatc --python -o ${python_out} ${CMAKE_SOURCE_DIR}/protocol/splitray.fbs
  DEPENDS ${CMAKE_SOURCE_DIR}/protocol/splitray.fbs
  COMMENT "flatc: Python from splitray.fbs")
add_custom_target(python_protocol ALL DEPENDS ${python_out}/splitray/wire/Message.py)
add_test(NAME PythonClient.DecodesAFrame
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/python_client.py $<TARGET_FILE:precompute_node> ${python_out}
          ${CMAKE_SOURCE_DIR}/protocol/README.md)
set_tests_properties(PythonClient.DecodesAFrame PROPERTIES TIMEOUT 120)

gtest_discover_tests(splitray_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${CMAKE_CURRENT_SOURCE_DIR}/schedule.cmake)

add_subdirectory(fuzz)
