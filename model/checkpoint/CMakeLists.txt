# Placeholder until the sources land.
add_library(depth_checkpoint INTERFACE)
target_link_libraries(depth_checkpoint INTERFACE ${TORCH_LIBRARIES})
target_include_directories(depth_checkpoint INTERFACE ${PROJECT_SOURCE_DIR})
