# The libFuzzer harnesses: the scene parser with --set overrides, the raster loader and
# the GeoJSON places reader (docs/robustness.md).
# - RIVULET_FUZZ (clang, preset fuzz): fuzz_NAME, libFuzzer's driver; scripts/fuzz.sh
#   builds and runs them on the corpus in fuzz/corpus/NAME.
# - otherwise, with the tests: fuzz_replay_NAME, which replays the committed corpus
#   through the same harness (ctest fuzz_replay_NAME; under the asan preset with ASan
#   and UBSan).
set(RIVULET_FUZZERS scene places raster)
if(RIVULET_FUZZ)
  foreach(name ${RIVULET_FUZZERS})
    add_executable(fuzz_${name} ${name}_fuzz.cpp)
    target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  endforeach()
  add_custom_target(fuzzers DEPENDS fuzz_scene fuzz_places fuzz_raster)
elseif(RIVULET_TESTS)
  foreach(name ${RIVULET_FUZZERS})
    add_executable(fuzz_${name} ${name}_fuzz.cpp replay_main.cpp)
    set_target_properties(fuzz_${name} PROPERTIES OUTPUT_NAME fuzz_replay_${name})
    add_test(NAME fuzz_replay_${name} COMMAND fuzz_${name} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
    set_tests_properties(fuzz_replay_${name} PROPERTIES TIMEOUT 600)
  endforeach()
else()
  return()
endif()
foreach(name ${RIVULET_FUZZERS})
  target_compile_options(fuzz_${name} PRIVATE ${RIVULET_WARNINGS})
  target_include_directories(fuzz_${name} PRIVATE ${CMAKE_SOURCE_DIR}/src)
  target_link_libraries(fuzz_${name} PRIVATE rivulet_lib)
  set_target_properties(fuzz_${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
endforeach()
target_link_libraries(fuzz_raster PRIVATE GDAL::GDAL)
