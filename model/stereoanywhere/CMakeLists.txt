# Placeholder until the sources land.
add_library(depth_stereoanywhere INTERFACE)
target_link_libraries(depth_stereoanywhere INTERFACE ${TORCH_LIBRARIES})
target_include_directories(depth_stereoanywhere INTERFACE ${PROJECT_SOURCE_DIR})
