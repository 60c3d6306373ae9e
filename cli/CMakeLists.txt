# The command-line shell of every binary (CLI11): shared options, one-line errors.
add_library(splitray_cli cli.cpp)
target_include_directories(splitray_cli PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(splitray_cli PUBLIC splitray_core CLI11::CLI11)
