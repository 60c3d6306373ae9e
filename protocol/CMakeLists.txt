# splitray_protocol: the flatbuffers schema (the protocol's one definition), message
# encode/verify/decode, the frame codec, the shared-memory ring and the ZeroMQ links.
find_package(PkgConfig REQUIRED)
pkg_check_modules(ZMQ REQUIRED IMPORTED_TARGET libzmq)
pkg_check_modules(LZ4 REQUIRED IMPORTED_TARGET liblz4)
pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)

set(schema ${CMAKE_CURRENT_SOURCE_DIR}/splitray.fbs)
set(generated ${CMAKE_CURRENT_BINARY_DIR}/splitray_generated.h)
add_custom_command(
  OUTPUT ${generated}
  COMMAND flatbuffers::flatc --cpp --scoped-enums --gen-mutable -o ${CMAKE_CURRENT_BINARY_DIR} ${schema}
  DEPENDS ${schema}
  COMMENT "flatc: C++ from splitray.fbs")

file(GLOB protocol_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
if(NOT protocol_sources)
  return()
endif()
add_library(splitray_protocol ${protocol_sources} ${generated})
target_include_directories(splitray_protocol PUBLIC ${PROJECT_SOURCE_DIR} PRIVATE ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(splitray_protocol
  PUBLIC splitray_core
  PRIVATE flatbuffers::flatbuffers PkgConfig::ZMQ PkgConfig::LZ4 PkgConfig::ZSTD rt)
