include(GoogleTest)

# The build's absolute paths live in this one generated object only.
configure_file(support/build_paths.cc.in ${CMAKE_CURRENT_BINARY_DIR}/support/build_paths.cc @ONLY)
add_library(depth_test_paths STATIC ${CMAKE_CURRENT_BINARY_DIR}/support/build_paths.cc)
target_include_directories(depth_test_paths PUBLIC ${PROJECT_SOURCE_DIR})

# depth_add_gtest(NAME SOURCES a.cc b.cc LIBS x y [TIMEOUT s]): one GoogleTest
# executable, its cases registered with CTest. Tests find ../shared and the
# built binaries through tests/support/build_paths.h.
function(depth_add_gtest name)
  cmake_parse_arguments(ARG "" "TIMEOUT" "SOURCES;LIBS" ${ARGN})
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 600)
  endif()
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} depth_test_paths
    GTest::gtest GTest::gmock GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT ${ARG_TIMEOUT})
endfunction()

add_subdirectory(model)
add_subdirectory(proto/wire)
add_subdirectory(server)
add_subdirectory(client)
add_subdirectory(hardening)
add_subdirectory(deploy)
add_subdirectory(e2e)
add_subdirectory(python)
