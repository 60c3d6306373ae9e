# Benchmarks measure and print JSON; they assert nothing.
add_executable(trace_bench trace_bench.cpp)
target_link_libraries(trace_bench PRIVATE splitray_core splitray_cli)

add_executable(frame_bench frame_bench.cpp)
target_link_libraries(frame_bench PRIVATE splitray_core splitray_cli)

add_executable(handoff_bench handoff_bench.cpp)
target_link_libraries(handoff_bench PRIVATE splitray_protocol splitray_cli)

add_executable(warp_bench warp_bench.cpp)
target_link_libraries(warp_bench PRIVATE splitray_core splitray_cli)
