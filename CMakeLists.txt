cmake_minimum_required(VERSION 3.25)
project(depth_service VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
  set(CMAKE_C_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

# OFF builds only model/ and its benchmark, e.g. against an official (CUDA)
# LibTorch distribution on a GPU host: -DDEPTH_BUILD_SERVICE=OFF -DCMAKE_PREFIX_PATH=<libtorch>.
option(DEPTH_BUILD_SERVICE "Build the server, client and tests" ON)
option(DEPTH_BUILD_TESTS "Build the tests" ON)

find_package(Torch REQUIRED)

# The LibTorch headers parsed once for every LibTorch translation unit: one
# precompiled header (in a tiny library of its own) that the model libraries,
# the engines and the LibTorch tests reuse. A cold build otherwise spends most
# of its time re-parsing torch/torch.h.
option(DEPTH_PRECOMPILED_HEADERS "Precompile the LibTorch headers shared by the big targets" ON)
if(DEPTH_PRECOMPILED_HEADERS)
  file(WRITE ${CMAKE_BINARY_DIR}/torch_pch.cc "// The precompiled LibTorch header's own unit.\n")
  add_library(depth_torch_pch STATIC ${CMAKE_BINARY_DIR}/torch_pch.cc)
  target_link_libraries(depth_torch_pch PRIVATE ${TORCH_LIBRARIES})
  target_precompile_headers(depth_torch_pch PRIVATE <torch/torch.h>)
  set_target_properties(depth_torch_pch PROPERTIES POSITION_INDEPENDENT_CODE ON)
endif()
# depth_use_torch_pch(TARGET...): those targets compile with the shared header.
function(depth_use_torch_pch)
  if(DEPTH_PRECOMPILED_HEADERS)
    foreach(target IN LISTS ARGN)
      set_target_properties(${target} PROPERTIES POSITION_INDEPENDENT_CODE ON)
      target_precompile_headers(${target} REUSE_FROM depth_torch_pch)
    endforeach()
  endif()
endfunction()

add_subdirectory(model)

# Sanitizer builds (scripts/sanitize.sh), e.g. -DDEPTH_SANITIZE_FLAGS="-fsanitize=thread".
# model/ above stays uninstrumented, so it shares the compiler cache with the
# main build; its hostile input (checkpoints) is the fuzzers' (fuzz/).
set(DEPTH_SANITIZE_FLAGS "" CACHE STRING "Sanitizer flags for everything but model/")
if(DEPTH_SANITIZE_FLAGS)
  separate_arguments(depth_sanitize UNIX_COMMAND "${DEPTH_SANITIZE_FLAGS}")
  add_compile_options(${depth_sanitize} -fno-omit-frame-pointer -g)
  add_link_options(${depth_sanitize})
endif()

if(DEPTH_BUILD_SERVICE)
  find_package(Threads REQUIRED)
  find_package(Protobuf REQUIRED)
  find_package(gRPC CONFIG REQUIRED)
  find_package(absl CONFIG REQUIRED)
  find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs calib3d videoio)
  find_package(prometheus-cpp CONFIG REQUIRED)
  find_package(OpenSSL REQUIRED)
  add_subdirectory(proto)
  add_subdirectory(client)
  add_subdirectory(server)
endif()

add_subdirectory(bench)

if(DEPTH_BUILD_SERVICE AND DEPTH_BUILD_TESTS)
  find_package(GTest REQUIRED)
  enable_testing()
  add_subdirectory(tests)
endif()

# libFuzzer targets (clang only; see fuzz/CMakeLists.txt and scripts/fuzz.sh).
option(DEPTH_BUILD_FUZZERS "Build the libFuzzer targets in fuzz/" OFF)
if(DEPTH_BUILD_SERVICE AND DEPTH_BUILD_FUZZERS)
  enable_testing()
  add_subdirectory(fuzz)
endif()
