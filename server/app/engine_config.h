// Which stereo engine a server runs, as a typed value with one text form:
// the --stereo_engine flag's values and the name printed for it.
#ifndef DEPTH_SERVER_APP_ENGINE_CONFIG_H_
#define DEPTH_SERVER_APP_ENGINE_CONFIG_H_

#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace depth::server {

enum class StereoEngineKind {
  kAuto,  // stereoanywhere when stereo_weights is set, else sgbm
  kSgbm,
  kStereoAnywhere,
};
// "auto", "sgbm", "stereoanywhere"; INVALID_ARGUMENT naming --stereo_engine.
absl::StatusOr<StereoEngineKind> ParseStereoEngineKind(absl::string_view name);
std::string StereoEngineKindName(StereoEngineKind kind);
// Abseil flag support (argument-dependent lookup) for --stereo_engine.
bool AbslParseFlag(absl::string_view text, StereoEngineKind* kind, std::string* error);
std::string AbslUnparseFlag(StereoEngineKind kind);

}  // namespace depth::server

#endif  // DEPTH_SERVER_APP_ENGINE_CONFIG_H_
