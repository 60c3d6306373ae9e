# precompute_node: the service as a library (tests drive it in-process too) and a thin main.
add_library(splitray_precompute options.cpp service.cpp)
target_include_directories(splitray_precompute PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(splitray_precompute PUBLIC splitray_protocol PRIVATE splitray_cli)

add_executable(precompute_node main.cpp)
target_link_libraries(precompute_node PRIVATE splitray_precompute)
