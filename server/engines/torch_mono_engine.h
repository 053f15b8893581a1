// Monocular engines backed by LibTorch models (native Depth Anything v2 or any
// TorchScript VFM). One loaded model is shared by every worker instance.
#ifndef DEPTH_SERVER_ENGINES_TORCH_MONO_ENGINE_H_
#define DEPTH_SERVER_ENGINES_TORCH_MONO_ENGINE_H_

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "server/engines/engine.h"

namespace depth::server {

struct TorchMonoOptions {
  // Exactly one of the two.
  std::string depth_anything_v2_weights;
  std::string torchscript_path;
  // Depth Anything v2 input size S.
  int input_size = 518;
  // "cpu", "cuda", "cuda:N".
  std::string device = "cpu";
  // Depth Anything v2 compute precision: "fp32" (exact to the reference),
  // "bf16" (autocast; faster on CPUs with AVX-512 BF16, maps differ by about
  // 0.02 on average) or "fp16" (CUDA autocast).
  std::string precision = "fp32";
};

// Loads the model (INVALID_ARGUMENT for bad options, NOT_FOUND / INTERNAL
// when the file cannot be read or does not fit).
absl::StatusOr<std::unique_ptr<MonoEngineFactory>> CreateTorchMonoEngine(
    const TorchMonoOptions& options);

}  // namespace depth::server

#endif  // DEPTH_SERVER_ENGINES_TORCH_MONO_ENGINE_H_
