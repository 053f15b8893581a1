// Turning raw element bytes of a checkpoint into tensors, shared by the
// safetensors and torch.save readers.
#ifndef DEPTH_MODEL_CHECKPOINT_TENSOR_BYTES_H_
#define DEPTH_MODEL_CHECKPOINT_TENSOR_BYTES_H_

#include <torch/types.h>

#include <cstdint>
#include <string_view>

namespace depth::model {

// numel(shape) * element size of dtype; throws CheckpointError on a negative
// dimension or when the product overflows int64.
std::int64_t ByteSize(torch::IntArrayRef shape, torch::ScalarType dtype);

// A new contiguous CPU tensor holding a copy of `bytes` (elements stored
// little-endian unless `big_endian`). bytes.size() must equal
// ByteSize(shape, dtype). Bool bytes are normalised to 0/1.
torch::Tensor TensorFromBytes(std::string_view bytes, torch::ScalarType dtype,
                              torch::IntArrayRef shape, bool big_endian = false);

}  // namespace depth::model

#endif  // DEPTH_MODEL_CHECKPOINT_TENSOR_BYTES_H_
