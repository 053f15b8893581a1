include(GoogleTest)

# The build's absolute paths live in this one generated object only.
configure_file(support/build_paths.cc.in ${CMAKE_CURRENT_BINARY_DIR}/support/build_paths.cc @ONLY)
add_library(depth_test_paths STATIC ${CMAKE_CURRENT_BINARY_DIR}/support/build_paths.cc)
target_include_directories(depth_test_paths PUBLIC ${PROJECT_SOURCE_DIR})

# depth_add_gtest(NAME SOURCES a.cc b.cc LIBS x y [TIMEOUT s] [SANITIZE modes]):
# one GoogleTest executable, its cases registered with CTest. Tests find
# ../shared and the built binaries through tests/support/build_paths.h.
#
# Sanitizers (scripts/sanitize.sh): every test runs under ASan + UBSan and
# TSan unless SANITIZE (or DEPTH_TEST_SANITIZE, set in a folder's
# CMakeLists.txt for all its tests) names fewer modes: "asan", "tsan", or ""
# for LibTorch-heavy tests, which take minutes uninstrumented and would only
# exercise the uninstrumented LibTorch. The lists are written at configure
# time to <build>/sanitize_<mode>_tests.txt, and the target
# sanitize_<mode>_tests builds them.
set(DEPTH_SANITIZE_MODES asan tsan)
set(DEPTH_TEST_SANITIZE ${DEPTH_SANITIZE_MODES})
function(depth_add_gtest name)
  cmake_parse_arguments(ARG "" "TIMEOUT" "SOURCES;LIBS;SANITIZE" ${ARGN})
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 600)
  endif()
  if(NOT DEFINED ARG_SANITIZE AND NOT "SANITIZE" IN_LIST ARG_KEYWORDS_MISSING_VALUES)
    set(ARG_SANITIZE ${DEPTH_TEST_SANITIZE})
  endif()
  foreach(mode IN LISTS ARG_SANITIZE)
    set_property(GLOBAL APPEND PROPERTY DEPTH_SANITIZE_${mode}_TESTS ${name})
  endforeach()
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

foreach(mode IN LISTS DEPTH_SANITIZE_MODES)
  get_property(tests GLOBAL PROPERTY DEPTH_SANITIZE_${mode}_TESTS)
  list(JOIN tests "\n" lines)
  file(WRITE ${CMAKE_BINARY_DIR}/sanitize_${mode}_tests.txt "${lines}\n")
  add_custom_target(sanitize_${mode}_tests)
  add_dependencies(sanitize_${mode}_tests ${tests})
endforeach()
