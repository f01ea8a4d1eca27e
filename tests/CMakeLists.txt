find_package(GTest REQUIRED)
include(GoogleTest)

file(GLOB_RECURSE RIVULET_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
add_executable(rivulet_tests ${RIVULET_TEST_SOURCES})
target_compile_options(rivulet_tests PRIVATE ${RIVULET_WARNINGS})
target_include_directories(rivulet_tests PRIVATE ${CMAKE_SOURCE_DIR}/src ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(rivulet_tests PRIVATE rivulet_lib GTest::gtest GTest::gtest_main GDAL::GDAL PkgConfig::PANGOCAIRO)
target_compile_definitions(rivulet_tests PRIVATE RIVULET_BINARY="$<TARGET_FILE:rivulet>")
# The golden hashes (tests/sim/golden_test.cpp) are those of the default build.
if(CMAKE_BUILD_TYPE STREQUAL "Release" AND NOT RIVULET_SANITIZE AND RIVULET_NATIVE)
  target_compile_definitions(rivulet_tests PRIVATE RIVULET_GOLDEN_BUILD=1)
endif()
# ctest runs tests side by side (-j), each with its own OpenMP team: threads that
# spin while they wait would take the cores from the others (a whole run 92 s -> 32 s
# on 2 cores with passive waiting).
set(RIVULET_TEST_ENV "OMP_WAIT_POLICY=PASSIVE")
gtest_discover_tests(rivulet_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600 ENVIRONMENT ${RIVULET_TEST_ENV})

# The command-line contract: exit statuses, messages, files written or not.
add_test(NAME cli COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli/cli_test.sh $<TARGET_FILE:rivulet>)
set_tests_properties(cli PROPERTIES TIMEOUT 600 ENVIRONMENT ${RIVULET_TEST_ENV})

# The layers of docs/architecture.md: every include points down.
find_package(Python3 COMPONENTS Interpreter REQUIRED)
add_test(NAME layers COMMAND ${Python3_EXECUTABLE} ${CMAKE_SOURCE_DIR}/scripts/check_layers.py ${CMAKE_SOURCE_DIR})

# Particle and carpet files read back through VTK's own reader (Debian's python3-vtk9,
# for Debian's Python): their georeference lands every particle on terrain.tif.
find_program(RIVULET_SYSTEM_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH)
add_test(NAME vtk_georef COMMAND ${RIVULET_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/io/vtk_georef_test.py $<TARGET_FILE:rivulet>)
set_tests_properties(vtk_georef PROPERTIES TIMEOUT 300 ENVIRONMENT ${RIVULET_TEST_ENV})

# The installed tree: examples/cpp built against it with find_package and pkg-config.
add_test(NAME install COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/install/install_test.sh ${CMAKE_BINARY_DIR} ${CMAKE_SOURCE_DIR})
set_tests_properties(install PROPERTIES TIMEOUT 300 ENVIRONMENT ${RIVULET_TEST_ENV})

# The Python module and its example, through pytest (Debian's python3-pytest).
if(RIVULET_PYTHON)
  add_test(NAME python_module COMMAND ${RIVULET_SYSTEM_PYTHON} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/python)
  set_tests_properties(python_module PROPERTIES TIMEOUT 600
                       ENVIRONMENT "${RIVULET_TEST_ENV};PYTHONPATH=${CMAKE_BINARY_DIR}/python")
endif()
