#include "server/models/model_config.h"

#include <filesystem>

#include <google/protobuf/io/tokenizer.h>
#include <google/protobuf/text_format.h>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"

namespace depth::server {
namespace {

// Keeps the first error with its position (1-based, as editors count).
class FirstError final : public google::protobuf::io::ErrorCollector {
 public:
  void AddError(int line, google::protobuf::io::ColumnNumber column,
                const std::string& message) override {
    if (!error_.empty()) return;
    error_ = absl::StrCat(line + 1, ":", column + 1, ": ", message);
  }
  const std::string& error() const { return error_; }

 private:
  std::string error_;
};

absl::Status CheckOneOf(absl::string_view file_name, absl::string_view field,
                        const std::string& value, std::initializer_list<const char*> allowed) {
  for (const char* a : allowed) {
    if (value == a) return absl::OkStatus();
  }
  return absl::InvalidArgumentError(absl::StrCat(file_name, ": ", field, ": '", value,
                                                 "' is not one of ", absl::StrJoin(allowed, ", ")));
}

}  // namespace

absl::StatusOr<depth::v1::ModelConfig> ParseModelConfig(absl::string_view text,
                                                        absl::string_view file_name) {
  depth::v1::ModelConfig config;
  FirstError errors;
  google::protobuf::TextFormat::Parser parser;
  parser.RecordErrorsTo(&errors);
  if (!parser.ParseFromString(std::string(text), &config)) {
    return absl::InvalidArgumentError(absl::StrCat(file_name, ":", errors.error()));
  }
  if (config.engine().empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat(file_name, ": engine: required (sgbm or stereoanywhere)"));
  }
  if (absl::Status s = CheckOneOf(file_name, "engine", config.engine(), {"sgbm", "stereoanywhere"});
      !s.ok()) {
    return s;
  }
  if (config.engine() == "stereoanywhere" && config.stereo_weights().empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat(file_name, ": stereo_weights: required by engine stereoanywhere"));
  }
  if (config.engine() == "sgbm" && !config.stereo_weights().empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat(file_name, ": stereo_weights: engine sgbm has no weights"));
  }
  if (config.engine() != "sgbm" && config.max_disparity() != 0) {
    return absl::InvalidArgumentError(absl::StrCat(
        file_name, ": max_disparity: only engine sgbm has a search range"));
  }
  if (absl::Status s =
          CheckOneOf(file_name, "vfm_encoder", config.vfm_encoder(), {"", "vits", "vitb", "vitl"});
      !s.ok()) {
    return s;
  }
  if (!config.vfm_encoder().empty() && config.vfm_weights().empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat(file_name, ": vfm_encoder: set without vfm_weights"));
  }
  if (absl::Status s =
          CheckOneOf(file_name, "precision", config.precision(), {"", "fp32", "bf16", "fp16"});
      !s.ok()) {
    return s;
  }
  return config;
}

depth::v1::ModelConfig ResolvePaths(depth::v1::ModelConfig config, absl::string_view model_dir) {
  auto resolve = [model_dir](const std::string& path) {
    if (path.empty() || std::filesystem::path(path).is_absolute()) return path;
    return (std::filesystem::path(std::string(model_dir)) / path).lexically_normal().string();
  };
  config.set_stereo_weights(resolve(config.stereo_weights()));
  config.set_vfm_weights(resolve(config.vfm_weights()));
  return config;
}

std::vector<std::string> NamedFiles(const depth::v1::ModelConfig& config) {
  std::vector<std::string> files;
  for (const std::string* path : {&config.stereo_weights(), &config.vfm_weights()}) {
    if (!path->empty()) files.push_back(*path);
  }
  return files;
}

bool IsTorchScriptVfm(absl::string_view vfm_weights) {
  return absl::EndsWith(vfm_weights, ".pt");
}

}  // namespace depth::server
