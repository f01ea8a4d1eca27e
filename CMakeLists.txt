cmake_minimum_required(VERSION 3.25)
project(rivulet VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(RIVULET_WERROR "Treat warnings as errors" OFF)
option(RIVULET_SANITIZE "Build with AddressSanitizer and UBSan" OFF)
option(RIVULET_FUZZ "Build the libFuzzer harnesses in fuzz/ (clang), everything with ASan and UBSan" OFF)
option(RIVULET_TESTS "Build the tests" ON)
option(RIVULET_BENCH "Build the benchmarks" ON)

include(GNUInstallDirs)
find_package(OpenMP REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(TOMLPP REQUIRED IMPORTED_TARGET tomlplusplus)
# Charts and maps: cairo draws, pango lays out the text.
pkg_check_modules(PANGOCAIRO REQUIRED IMPORTED_TARGET pangocairo cairo)
find_package(CLI11 REQUIRED)
find_package(fmt REQUIRED)
find_package(nlohmann_json REQUIRED)
# OpenGL 4.5 through EGL, headless: the GL carpet (Mesa's llvmpipe where there is no GPU).
find_package(OpenGL REQUIRED COMPONENTS OpenGL EGL)
find_package(GDAL CONFIG QUIET)
if(NOT GDAL_FOUND)
  find_package(GDAL REQUIRED)
endif()

set(RIVULET_WARNINGS -Wall -Wextra -Wpedantic)
# The SIMD layer's lane types are wider than a generic target's registers; GCC then
# notes that passing them changes the ABI. They never cross a library boundary.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  list(APPEND RIVULET_WARNINGS -Wno-psabi)
endif()
if(RIVULET_WERROR)
  list(APPEND RIVULET_WARNINGS -Werror)
endif()
# UBSan's float-cast-overflow is named: GCC's -fsanitize=undefined leaves it out (a
# float out of an int's range cast to the int is undefined too). Every report halts.
set(RIVULET_SANITIZERS address,undefined,float-cast-overflow)
if(RIVULET_SANITIZE OR RIVULET_FUZZ)
  add_compile_options(-fsanitize=${RIVULET_SANITIZERS} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${RIVULET_SANITIZERS})
endif()
if(RIVULET_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "RIVULET_FUZZ needs clang (libFuzzer): configure with the fuzz preset, "
                        "or -DCMAKE_CXX_COMPILER=clang++")
  endif()
  # Coverage for libFuzzer in the library too; the harnesses link libFuzzer's main.
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()
if(CMAKE_BUILD_TYPE STREQUAL "Release")
  add_compile_options(-O3)
endif()
# Nothing reads errno after a math call: without it sqrt is one instruction, and the
# loops that call it vectorize.
add_compile_options(-fno-math-errno)
# Code for the CPU that builds it (AVX2/AVX-512 where present): the SPH sums gain
# about a third. Turn off for a binary that must run on other x86-64 machines.
option(RIVULET_NATIVE "Compile for the building machine's CPU (-march=native)" ON)
if(RIVULET_NATIVE)
  include(CheckCXXCompilerFlag)
  check_cxx_compiler_flag(-march=native RIVULET_HAS_MARCH_NATIVE)
  if(RIVULET_HAS_MARCH_NATIVE)
    add_compile_options(-march=native)
  endif()
endif()

# The built-in scenes are compiled into the binary so that `rivulet run NAME` works from anywhere.
file(GLOB RIVULET_SCENE_FILES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/scenes/*.toml)
set(RIVULET_SCENES_CPP ${CMAKE_BINARY_DIR}/generated/builtin_scenes.cpp)
add_custom_command(
  OUTPUT ${RIVULET_SCENES_CPP}
  COMMAND ${CMAKE_COMMAND} -DOUT=${RIVULET_SCENES_CPP} -DSCENE_DIR=${CMAKE_SOURCE_DIR}/scenes
          -P ${CMAKE_SOURCE_DIR}/cmake/embed_scenes.cmake
  DEPENDS ${RIVULET_SCENE_FILES} ${CMAKE_SOURCE_DIR}/cmake/embed_scenes.cmake
  COMMENT "Embedding built-in scenes")

# The commit the library is built from (rivulet::build_commit()), refreshed at every build.
set(RIVULET_COMMIT_CPP ${CMAKE_BINARY_DIR}/generated/commit.cpp)
add_custom_target(rivulet_commit
  COMMAND ${CMAKE_COMMAND} -DOUT=${RIVULET_COMMIT_CPP} -DSRC=${CMAKE_SOURCE_DIR} -DVERSION=${PROJECT_VERSION} -P ${CMAKE_SOURCE_DIR}/cmake/commit.cmake
  BYPRODUCTS ${RIVULET_COMMIT_CPP}
  COMMENT "Recording the commit")

file(GLOB_RECURSE RIVULET_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/src/*.cpp)
add_library(rivulet_lib STATIC ${RIVULET_SOURCES} ${RIVULET_SCENES_CPP} ${RIVULET_COMMIT_CPP})
add_dependencies(rivulet_lib rivulet_commit)
target_include_directories(rivulet_lib PUBLIC $<BUILD_INTERFACE:${CMAKE_SOURCE_DIR}/include>
                           $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}> PRIVATE ${CMAKE_SOURCE_DIR}/src)
target_compile_options(rivulet_lib PRIVATE ${RIVULET_WARNINGS})
target_compile_definitions(rivulet_lib PRIVATE RIVULET_VERSION="${PROJECT_VERSION}"
                           RIVULET_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
# librivulet.a, rivulet::rivulet once installed; position independent, so that the
# Python module (a shared object) can link it.
set_target_properties(rivulet_lib PROPERTIES OUTPUT_NAME rivulet EXPORT_NAME rivulet POSITION_INDEPENDENT_CODE ON)
add_library(rivulet::rivulet ALIAS rivulet_lib)
target_link_libraries(rivulet_lib PUBLIC OpenMP::OpenMP_CXX PRIVATE PkgConfig::TOMLPP fmt::fmt
                      nlohmann_json::nlohmann_json GDAL::GDAL PkgConfig::PANGOCAIRO OpenGL::OpenGL OpenGL::EGL)

add_executable(rivulet apps/rivulet/main.cpp apps/rivulet/bench_step.cpp apps/rivulet/bench_neighbors.cpp apps/rivulet/bench_paper.cpp
               apps/rivulet/bench_carpet.cpp apps/rivulet/view.cpp)
target_compile_options(rivulet PRIVATE ${RIVULET_WARNINGS})
# The viewer: GLFW for the window, Dear ImGui (Debian's static library with its
# GLFW and OpenGL 3 back ends) for the panel.
pkg_check_modules(GLFW REQUIRED IMPORTED_TARGET glfw3)
find_library(IMGUI_LIBRARY imgui REQUIRED)
find_library(STB_LIBRARY stb REQUIRED)  # imgui's font rasteriser
find_path(IMGUI_INCLUDE imgui.h PATH_SUFFIXES imgui REQUIRED)
target_include_directories(rivulet PRIVATE ${IMGUI_INCLUDE} ${IMGUI_INCLUDE}/backends)
target_link_libraries(rivulet PRIVATE rivulet_lib CLI11::CLI11 fmt::fmt ${IMGUI_LIBRARY} ${STB_LIBRARY} PkgConfig::GLFW
                      OpenGL::OpenGL ${CMAKE_DL_LIBS})
set_target_properties(rivulet PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})

# The Python module (pybind11, for Debian's Python): build/<preset>/python/rivulet*.so;
# PYTHONPATH=build/release/python python3 -c "import rivulet".
option(RIVULET_PYTHON "Build the Python module" ON)
if(RIVULET_PYTHON)
  if(EXISTS /usr/bin/python3 AND NOT DEFINED PYTHON_EXECUTABLE)
    set(PYTHON_EXECUTABLE /usr/bin/python3)
  endif()
  find_package(pybind11 CONFIG REQUIRED)
  pybind11_add_module(rivulet_python NO_EXTRAS python/rivulet_module.cpp)  # no LTO: the link stays quick
  set_target_properties(rivulet_python PROPERTIES OUTPUT_NAME rivulet LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python)
  target_link_libraries(rivulet_python PRIVATE rivulet_lib)
endif()

if(RIVULET_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(RIVULET_BENCH)
  add_subdirectory(bench)
endif()
# The fuzz harnesses: libFuzzer's with RIVULET_FUZZ, else corpus replays among the tests.
add_subdirectory(fuzz)

# Install: the library, its public headers, the command line, the CMake package
# (find_package(rivulet): rivulet::rivulet) and a pkg-config file.
include(CMakePackageConfigHelpers)
install(TARGETS rivulet_lib EXPORT rivuletTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(TARGETS rivulet RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY ${CMAKE_SOURCE_DIR}/include/rivulet DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT rivuletTargets NAMESPACE rivulet:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/rivulet)
configure_package_config_file(${CMAKE_SOURCE_DIR}/cmake/rivuletConfig.cmake.in
                              ${CMAKE_BINARY_DIR}/rivuletConfig.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/rivulet)
write_basic_package_version_file(${CMAKE_BINARY_DIR}/rivuletConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_BINARY_DIR}/rivuletConfig.cmake ${CMAKE_BINARY_DIR}/rivuletConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/rivulet)
configure_file(${CMAKE_SOURCE_DIR}/cmake/rivulet.pc.in ${CMAKE_BINARY_DIR}/rivulet.pc @ONLY)
install(FILES ${CMAKE_BINARY_DIR}/rivulet.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
install(FILES ${CMAKE_SOURCE_DIR}/LICENSE ${CMAKE_SOURCE_DIR}/README.md ${CMAKE_SOURCE_DIR}/CHANGELOG.md
        DESTINATION ${CMAKE_INSTALL_DATADIR}/doc/rivulet)
