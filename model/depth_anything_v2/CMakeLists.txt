# Placeholder until the sources land.
add_library(depth_vfm INTERFACE)
target_link_libraries(depth_vfm INTERFACE ${TORCH_LIBRARIES})
target_include_directories(depth_vfm INTERFACE ${PROJECT_SOURCE_DIR})
