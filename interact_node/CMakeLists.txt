# interact_node: the library holds everything testable (options, scripts, the interaction
# loop); main.cpp only parses and runs.
add_library(splitray_interact interact_app.cpp options.cpp remote.cpp script.cpp session.cpp)
target_include_directories(splitray_interact PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(splitray_interact PUBLIC splitray_core splitray_protocol PRIVATE nlohmann_json::nlohmann_json)

add_executable(interact_node main.cpp)
target_link_libraries(interact_node PRIVATE splitray_interact)
