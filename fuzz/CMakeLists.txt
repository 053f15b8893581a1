# libFuzzer targets (clang only). Configure with -DDEPTH_BUILD_FUZZERS=ON and
# CMAKE_CXX_FLAGS="-fsanitize=address,undefined,fuzzer-no-link" so that the
# code under test is instrumented too (scripts/fuzz.sh does both).
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "DEPTH_BUILD_FUZZERS needs clang (e.g. CXX=clang++-14)")
endif()


# depth_add_fuzzer(NAME LIBS ...): NAME.cc as a fuzzer, plus a CTest smoke run
# of a few seconds from the committed seeds in corpus/NAME (new inputs go to
# the build dir, never into the source tree).
function(depth_add_fuzzer name)
  cmake_parse_arguments(ARG "" "" "LIBS" ${ARGN})
  add_executable(${name} ${name}.cc)
  target_link_libraries(${name} PRIVATE ${ARG_LIBS})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
  set(work ${CMAKE_BINARY_DIR}/fuzz/corpus_${name})
  file(MAKE_DIRECTORY ${work})
  add_test(NAME ${name}_smoke
           COMMAND ${name} -max_total_time=${DEPTH_FUZZ_SMOKE_SECONDS} -timeout=3 -rss_limit_mb=4096
                   -artifact_prefix=${CMAKE_BINARY_DIR}/fuzz/${name}- ${work}
                   ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
  # As scripts/fuzz.sh: uninstrumented LibTorch/OpenCV keep allocations to exit.
  set_tests_properties(${name}_smoke PROPERTIES TIMEOUT 300 LABELS fuzz
                       ENVIRONMENT ASAN_OPTIONS=detect_leaks=0)
endfunction()

set(DEPTH_FUZZ_SMOKE_SECONDS 5 CACHE STRING "Seconds each fuzzer runs under CTest")
depth_add_fuzzer(decode_image_fuzzer LIBS depth_codec)
depth_add_fuzzer(stereo_request_fuzzer LIBS depth_codec)
depth_add_fuzzer(torch_checkpoint_fuzzer LIBS depth_checkpoint)
depth_add_fuzzer(safetensors_fuzzer LIBS depth_checkpoint)
