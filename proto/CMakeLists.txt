# Generates C++ for the API and the standard health protocol into the build tree.
set(DEPTH_PROTO_GEN_DIR ${CMAKE_CURRENT_BINARY_DIR}/gen)
file(MAKE_DIRECTORY ${DEPTH_PROTO_GEN_DIR})
find_program(GRPC_CPP_PLUGIN grpc_cpp_plugin REQUIRED)

set(protos depth/v1/depth_service depth/v1/model_config grpc/health/v1/health)
set(generated_messages)
set(generated_services)
foreach(p IN LISTS protos)
  set(out ${DEPTH_PROTO_GEN_DIR}/${p}.pb.cc ${DEPTH_PROTO_GEN_DIR}/${p}.pb.h
          ${DEPTH_PROTO_GEN_DIR}/${p}.grpc.pb.cc ${DEPTH_PROTO_GEN_DIR}/${p}.grpc.pb.h)
  add_custom_command(
    OUTPUT ${out}
    COMMAND protobuf::protoc
      --proto_path=${CMAKE_CURRENT_SOURCE_DIR}
      --cpp_out=${DEPTH_PROTO_GEN_DIR}
      --grpc_out=${DEPTH_PROTO_GEN_DIR}
      --plugin=protoc-gen-grpc=${GRPC_CPP_PLUGIN}
      ${CMAKE_CURRENT_SOURCE_DIR}/${p}.proto
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${p}.proto
    COMMENT "protoc ${p}.proto")
  list(APPEND generated_messages ${DEPTH_PROTO_GEN_DIR}/${p}.pb.cc ${DEPTH_PROTO_GEN_DIR}/${p}.pb.h)
  list(APPEND generated_services ${DEPTH_PROTO_GEN_DIR}/${p}.grpc.pb.cc ${DEPTH_PROTO_GEN_DIR}/${p}.grpc.pb.h)
endforeach()

include(GNUInstallDirs)
# The messages alone (protobuf, no gRPC), for code that never touches a
# channel: the wire codec, request codec, fuzzers.
add_library(depth_proto_messages STATIC ${generated_messages})
# Installed, the generated headers sit beside the client's (client/CMakeLists.txt).
target_include_directories(depth_proto_messages PUBLIC
  $<BUILD_INTERFACE:${DEPTH_PROTO_GEN_DIR}> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(depth_proto_messages PUBLIC protobuf::libprotobuf)
set_target_properties(depth_proto_messages PROPERTIES POSITION_INDEPENDENT_CODE ON
  EXPORT_NAME proto_messages)
# The service stubs.
add_library(depth_proto STATIC ${generated_services})
target_link_libraries(depth_proto PUBLIC depth_proto_messages gRPC::grpc++)
set_target_properties(depth_proto PROPERTIES POSITION_INDEPENDENT_CODE ON EXPORT_NAME proto)
set(DEPTH_PROTO_GEN_DIR ${DEPTH_PROTO_GEN_DIR} PARENT_SCOPE)
add_subdirectory(wire)
