#include "model/checkpoint/tensor_bytes.h"

#include <algorithm>
#include <cstring>
#include <string>

#include "model/checkpoint/checkpoint_error.h"

namespace depth::model {

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__,
              "checkpoint bytes are copied as host (little-endian) elements");

std::int64_t ByteSize(torch::IntArrayRef shape, torch::ScalarType dtype) {
  std::int64_t size = static_cast<std::int64_t>(c10::elementSize(dtype));
  for (const std::int64_t dim : shape) {
    if (dim < 0) {
      throw CheckpointError("negative dimension " + std::to_string(dim) + " in shape " +
                            c10::str(shape));
    }
    if (__builtin_mul_overflow(size, dim, &size)) {
      throw CheckpointError("byte size of shape " + c10::str(shape) + " overflows");
    }
  }
  return size;
}

torch::Tensor TensorFromBytes(std::string_view bytes, torch::ScalarType dtype,
                              torch::IntArrayRef shape, bool big_endian) {
  const std::int64_t size = ByteSize(shape, dtype);
  if (static_cast<std::uint64_t>(size) != bytes.size()) {
    throw CheckpointError(std::to_string(bytes.size()) + " bytes cannot hold " +
                          std::string(c10::toString(dtype)) + " of shape " + c10::str(shape) +
                          " (" + std::to_string(size) + " bytes)");
  }
  torch::Tensor tensor = torch::empty(shape, torch::dtype(dtype));
  auto* data = static_cast<unsigned char*>(tensor.data_ptr());
  if (!bytes.empty()) std::memcpy(data, bytes.data(), bytes.size());
  const std::size_t item = c10::elementSize(dtype);
  if (big_endian && item > 1) {
    for (std::size_t at = 0; at < bytes.size(); at += item) {
      std::reverse(data + at, data + at + item);
    }
  }
  // Any byte but 0 or 1 in a bool tensor is undefined behaviour downstream.
  if (dtype == torch::kBool) {
    for (std::size_t at = 0; at < bytes.size(); ++at) data[at] = data[at] != 0;
  }
  return tensor;
}

}  // namespace depth::model
