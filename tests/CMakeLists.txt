find_package(GTest REQUIRED)
include(GoogleTest)

file(GLOB_RECURSE RIVULET_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
add_executable(rivulet_tests ${RIVULET_TEST_SOURCES})
target_compile_options(rivulet_tests PRIVATE ${RIVULET_WARNINGS})
target_include_directories(rivulet_tests PRIVATE ${CMAKE_SOURCE_DIR}/src ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(rivulet_tests PRIVATE rivulet_lib GTest::gtest GTest::gtest_main GDAL::GDAL)
target_compile_definitions(rivulet_tests PRIVATE RIVULET_BINARY="$<TARGET_FILE:rivulet>")
gtest_discover_tests(rivulet_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)

# The command-line contract: exit statuses, messages, files written or not.
add_test(NAME cli COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli/cli_test.sh $<TARGET_FILE:rivulet>)
set_tests_properties(cli PROPERTIES TIMEOUT 600)
