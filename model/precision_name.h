// The native networks' compute precisions and their names ("fp32", "bf16",
// "fp16"), without LibTorch: the server's configuration holds and parses them
// too (server/engines/compute_options.h). What they do is in precision.h.
#ifndef DEPTH_MODEL_PRECISION_NAME_H_
#define DEPTH_MODEL_PRECISION_NAME_H_

#include <optional>
#include <string>
#include <string_view>

namespace depth::model {

enum class Precision {
  // float32 throughout: the outputs match the reference implementation.
  kFloat32,
  // Convolutions and matrix products in bfloat16 (CPU: fast with AVX-512
  // BF16 or AMX; CUDA), everything autocast keeps in fp32 stays there.
  kBFloat16,
  // As kBFloat16 with float16; CUDA only (CPU autocast has no fp16).
  kFloat16,
};

// The precision called `name` ("fp32", "bf16" or "fp16"); nullopt otherwise.
std::optional<Precision> PrecisionNamed(std::string_view name);
// The name PrecisionNamed reads back.
std::string PrecisionName(Precision precision);

}  // namespace depth::model

#endif  // DEPTH_MODEL_PRECISION_NAME_H_
