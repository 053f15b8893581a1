#include "server/app/engine_config.h"

#include "absl/strings/str_cat.h"

namespace depth::server {

absl::StatusOr<StereoEngineKind> ParseStereoEngineKind(absl::string_view name) {
  for (StereoEngineKind kind :
       {StereoEngineKind::kAuto, StereoEngineKind::kSgbm, StereoEngineKind::kStereoAnywhere}) {
    if (name == StereoEngineKindName(kind)) return kind;
  }
  return absl::InvalidArgumentError(
      absl::StrCat("--stereo_engine: unknown engine '", name, "' (auto, sgbm, stereoanywhere)"));
}

std::string StereoEngineKindName(StereoEngineKind kind) {
  switch (kind) {
    case StereoEngineKind::kSgbm: return "sgbm";
    case StereoEngineKind::kStereoAnywhere: return "stereoanywhere";
    default: return "auto";
  }
}

bool AbslParseFlag(absl::string_view text, StereoEngineKind* kind, std::string* error) {
  absl::StatusOr<StereoEngineKind> parsed = ParseStereoEngineKind(text);
  if (!parsed.ok()) {
    *error = std::string(parsed.status().message());
    return false;
  }
  *kind = *parsed;
  return true;
}

std::string AbslUnparseFlag(StereoEngineKind kind) { return StereoEngineKindName(kind); }

}  // namespace depth::server
