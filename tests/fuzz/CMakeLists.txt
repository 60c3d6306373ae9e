# Fuzz targets: one LLVMFuzzerTestOneInput per file, for every parser of untrusted bytes.
# By default each is linked with driver.cpp and runs as a bounded ctest over its corpus
# (corpus/<target>/) and mutations of it; with SPLITRAY_LIBFUZZER=ON they are real
# libFuzzer binaries for long runs instead (docs/reliability.md).

set(fuzz_targets decode gltf obj script shm_ring)
set(fuzz_libs_decode splitray_protocol)
set(fuzz_libs_gltf splitray_core)
set(fuzz_libs_obj splitray_core)
set(fuzz_libs_script splitray_interact)
set(fuzz_libs_shm_ring splitray_protocol)

add_custom_target(fuzz)
# The driver is the same for every target: compiled once.
if(NOT SPLITRAY_LIBFUZZER)
  add_library(fuzz_driver OBJECT driver.cpp)
endif()
foreach(t IN LISTS fuzz_targets)
  add_executable(fuzz_${t} fuzz_${t}.cpp)
  target_link_libraries(fuzz_${t} PRIVATE ${fuzz_libs_${t}})
  add_dependencies(fuzz fuzz_${t})
  if(SPLITRAY_LIBFUZZER)
    target_compile_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
    target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
  else()
    target_link_libraries(fuzz_${t} PRIVATE fuzz_driver)
    # Bounded: the corpus, then up to 3000 mutated inputs or 20 s, whichever comes first.
    add_test(NAME Fuzz.${t}
      COMMAND fuzz_${t} --runs 3000 --max-seconds 20 --seed 1 ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${t}
      WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
    set_tests_properties(Fuzz.${t} PROPERTIES LABELS fuzz TIMEOUT 120)
  endif()
endforeach()

# Writes the seed corpus (make_corpus.cpp says when to run it).
add_executable(fuzz_make_corpus make_corpus.cpp)
target_link_libraries(fuzz_make_corpus PRIVATE splitray_protocol nlohmann_json::nlohmann_json)
