# Checkpoint reading: torch.save archives, safetensors, state-dict loading.
add_library(depth_checkpoint STATIC
  checkpoint.cc
  crc32.cc
  json.cc
  read_file.cc
  safetensors.cc
  state_dict.cc
  tensor_bytes.cc
  torch_checkpoint.cc
  unpickler.cc
  zip_archive.cc
)
target_link_libraries(depth_checkpoint PUBLIC ${TORCH_LIBRARIES})
target_include_directories(depth_checkpoint PUBLIC ${PROJECT_SOURCE_DIR})
set_target_properties(depth_checkpoint PROPERTIES POSITION_INDEPENDENT_CODE ON)
depth_use_torch_pch(depth_checkpoint)
