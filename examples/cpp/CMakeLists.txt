# A program built on an installed rivulet: cmake -DCMAKE_PREFIX_PATH=<prefix> ..
cmake_minimum_required(VERSION 3.20)
project(rivulet_example LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(rivulet 0.1 REQUIRED)
add_executable(river_example main.cpp)
target_link_libraries(river_example PRIVATE rivulet::rivulet)
