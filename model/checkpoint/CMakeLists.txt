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

# Writing torch.save-style archives (zip_writer.h, pickle_writer.h) for the
# benchmarks and tests that need checkpoints without Python; the service does
# not link it.
add_library(depth_checkpoint_writer STATIC
  pickle_writer.cc
  zip_writer.cc
)
target_link_libraries(depth_checkpoint_writer PUBLIC depth_checkpoint)
set_target_properties(depth_checkpoint_writer PROPERTIES POSITION_INDEPENDENT_CODE ON)
