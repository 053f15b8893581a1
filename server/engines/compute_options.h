// Where and how the native networks compute (ComputeOptions), as typed values,
// and their text forms: the --device and --precision flag values and the
// names printed for them. LibTorch-free, part of the engine seam; the neural
// engines map these onto LibTorch (server/engines/torch_tensors.h), and that
// is where a device the build or machine lacks is refused.
//
// Parsing never blocks; errors are INVALID_ARGUMENT naming the flag and the
// accepted values.
#ifndef DEPTH_SERVER_ENGINES_COMPUTE_OPTIONS_H_
#define DEPTH_SERVER_ENGINES_COMPUTE_OPTIONS_H_

#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace depth::server {

// A compute device: the CPU, or a CUDA device by ordinal.
struct ComputeDevice {
  enum class Kind { kCpu, kCuda };
  // The ordinal of "cuda" without one: the thread's current CUDA device
  // (device 0 unless the process selected another).
  static constexpr int kCurrentCuda = -1;

  static ComputeDevice Cpu() { return {}; }
  static ComputeDevice Cuda(int ordinal = kCurrentCuda) { return {Kind::kCuda, ordinal}; }
  bool is_cuda() const { return kind == Kind::kCuda; }

  Kind kind = Kind::kCpu;
  // CUDA only: "cuda:N" -> N (>= 0), "cuda" -> kCurrentCuda; kCurrentCuda
  // for the CPU.
  int cuda_ordinal = kCurrentCuda;
};
bool operator==(const ComputeDevice& a, const ComputeDevice& b);
inline bool operator!=(const ComputeDevice& a, const ComputeDevice& b) { return !(a == b); }

// The arithmetic of the native networks' convolutions and matrix products.
enum class ComputePrecision {
  // float32 throughout: the outputs match the reference implementation.
  kFloat32,
  // Autocast to bfloat16, as the reference's --mixed_precision (torch.autocast):
  // faster on CPUs with AVX-512 BF16 or AMX, and on CUDA; outputs drift.
  kBFloat16,
  // Autocast to float16; CUDA only (CPU autocast has no fp16).
  kFloat16,
};

// Each default written once: the CPU at float32 (exact).
struct ComputeOptions {
  ComputeDevice device = ComputeDevice::Cpu();
  ComputePrecision precision = ComputePrecision::kFloat32;
};

// "cpu", "cuda" or "cuda:N" (N a decimal ordinal >= 0); INVALID_ARGUMENT
// naming --device otherwise.
absl::StatusOr<ComputeDevice> ParseComputeDevice(absl::string_view text);
// The text ParseComputeDevice reads back: "cpu", "cuda", "cuda:N".
std::string ComputeDeviceName(const ComputeDevice& device);

// "fp32", "bf16" or "fp16"; INVALID_ARGUMENT naming --precision otherwise.
absl::StatusOr<ComputePrecision> ParseComputePrecision(absl::string_view text);
// The text ParseComputePrecision reads back.
std::string ComputePrecisionName(ComputePrecision precision);

// Abseil flag support (found by argument-dependent lookup): ABSL_FLAG of these
// types parses with the functions above, and a bad value stops the program at
// flag parsing with their message.
bool AbslParseFlag(absl::string_view text, ComputeDevice* device, std::string* error);
std::string AbslUnparseFlag(const ComputeDevice& device);
bool AbslParseFlag(absl::string_view text, ComputePrecision* precision, std::string* error);
std::string AbslUnparseFlag(ComputePrecision precision);

}  // namespace depth::server

#endif  // DEPTH_SERVER_ENGINES_COMPUTE_OPTIONS_H_
