// A repository model's configuration: <repository>/<name>/model.pbtxt, in
// protobuf text format (proto/depth/v1/model_config.proto), and the files it
// names, resolved against the model's folder.
//
// Pure functions; errors name the file and, for parse errors, the line and
// column (INVALID_ARGUMENT), or the field of a bad value (INVALID_ARGUMENT).
#ifndef DEPTH_SERVER_MODELS_MODEL_CONFIG_H_
#define DEPTH_SERVER_MODELS_MODEL_CONFIG_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "depth/v1/model_config.pb.h"

namespace depth::server {

// The configuration file's name inside a model's folder.
inline constexpr char kModelConfigFile[] = "model.pbtxt";

// Parses `text` (read from `file_name`, which errors name) and checks its
// values: engine "sgbm" (no stereo_weights) or "stereoanywhere" (with them),
// vfm_encoder empty/vits/vitb/vitl, precision empty/fp32/bf16/fp16. Unknown
// fields are errors.
absl::StatusOr<depth::v1::ModelConfig> ParseModelConfig(absl::string_view text,
                                                        absl::string_view file_name);

// `config` with its relative paths made absolute against `model_dir`.
depth::v1::ModelConfig ResolvePaths(depth::v1::ModelConfig config, absl::string_view model_dir);

// The weight files `config` names (stereo_weights, vfm_weights), in field
// order, as written in it.
std::vector<std::string> NamedFiles(const depth::v1::ModelConfig& config);

// A TorchScript VFM (vfm_weights ending in ".pt"), else Depth Anything v2
// weights (.pth / .safetensors).
bool IsTorchScriptVfm(absl::string_view vfm_weights);

}  // namespace depth::server

#endif  // DEPTH_SERVER_MODELS_MODEL_CONFIG_H_
