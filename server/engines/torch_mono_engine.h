// Monocular engines backed by LibTorch models (native Depth Anything v2 or any
// TorchScript VFM). One loaded model is shared by every worker instance.
// Depth Anything v2 follows one of two conventions (model/depth_anything_v2/mono_convention.h):
// Stereo Anywhere's copy for the stereo pipeline's mono maps, upstream's
// infer_image for EstimateMono.
#ifndef DEPTH_SERVER_ENGINES_TORCH_MONO_ENGINE_H_
#define DEPTH_SERVER_ENGINES_TORCH_MONO_ENGINE_H_

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "server/engine_api/engine.h"

namespace depth::server {

struct TorchMonoOptions {
  // Exactly one of the two.
  std::string depth_anything_v2_weights;
  std::string torchscript_path;
  // Depth Anything v2 input size S.
  int input_size = 518;
  // Depth Anything v2's maps differ by about 0.02 on average in bf16.
  ComputeOptions compute;
};

// One loaded model behind two factories: `stereo_vfm` for the stereo
// pipeline's mono maps (Stereo Anywhere's convention) and `estimate_mono`
// for standalone monocular requests (upstream's); the same TorchScript module
// behind both. INVALID_ARGUMENT for bad options, NOT_FOUND / INTERNAL when
// the file cannot be read or does not fit.
struct TorchMonoEngines {
  std::unique_ptr<MonoEngineFactory> stereo_vfm;
  std::unique_ptr<MonoEngineFactory> estimate_mono;
};
absl::StatusOr<TorchMonoEngines> CreateTorchMonoEngines(const TorchMonoOptions& options);

}  // namespace depth::server

#endif  // DEPTH_SERVER_ENGINES_TORCH_MONO_ENGINE_H_
