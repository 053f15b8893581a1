#include "client/cli/server_commands.h"

#include <cstdio>

#include "absl/strings/str_cat.h"
#include "absl/strings/strip.h"
#include "absl/strings/str_format.h"
#include "client/depth_client.h"

namespace depth::client::cli {
namespace {

std::string FormatModel(const std::string& name, const v1::ModelIdentity& model) {
  if (model.engine().empty()) return absl::StrCat(name, ": none\n");
  return absl::StrFormat("%s:\n  engine: %s\n  model: %s\n  device: %s\n  dtype: %s\n", name,
                         model.engine(), model.model(), model.device(), model.dtype());
}

}  // namespace

absl::Status RunHealth(const ClientOptions& client, const std::string& service) {
  absl::StatusOr<std::unique_ptr<DepthClient>> depth = DepthClient::Create(client);
  if (!depth.ok()) return depth.status();
  absl::StatusOr<grpc::health::v1::HealthCheckResponse::ServingStatus> status =
      (*depth)->Health(service);
  if (!status.ok()) return status.status();
  const std::string name = grpc::health::v1::HealthCheckResponse::ServingStatus_Name(*status);
  std::printf("%s\n", name.c_str());
  if (*status != grpc::health::v1::HealthCheckResponse::SERVING) {
    return absl::UnavailableError(absl::StrCat("server ", client.target, " is ", name));
  }
  return absl::OkStatus();
}

std::string FormatServerInfo(const v1::ServerInfo& info) {
  std::string text = absl::StrCat("version: ", info.version(), "\n");
  absl::StrAppend(&text, FormatModel("stereo_model", info.stereo_model()));
  absl::StrAppend(&text, FormatModel("vfm_model", info.vfm_model()));
  if (!info.vfm_encoder().empty()) {
    absl::StrAppendFormat(&text, "vfm_encoder: %s\nvfm_input_size: %u\n", info.vfm_encoder(),
                          info.vfm_input_size());
  }
  absl::StrAppendFormat(&text,
                        "iterations: default %u, min %u, max %u\nmax_pixels: %u\n"
                        "max_message_bytes: %u\nstream_window: %u\n",
                        info.default_iterations(), info.min_iterations(),
                        info.max_iterations(), info.max_pixels(), info.max_message_bytes(),
                        info.stream_window());
  for (const v1::PoolInfo& pool : info.pools()) {
    absl::StrAppendFormat(&text,
                          "pool %s: workers %u, threads_per_worker %u, max_batch_size %u, "
                          "max_queue_delay_us %u, max_queue %u\n",
                          pool.name(), pool.workers(), pool.threads_per_worker(),
                          pool.max_batch_size(), pool.max_queue_delay_us(), pool.max_queue());
  }
  for (const v1::ModelStatus& model : info.models()) {
    const std::string state = v1::ModelState_Name(model.state());
    absl::StrAppendFormat(&text, "model %s%s: %s, version %s, engine %s%s%s\n", model.name(),
                          model.name() == info.default_model() ? " (default)" : "",
                          absl::StripPrefix(state, "MODEL_STATE_"),
                          model.version().empty() ? "-" : model.version(),
                          model.stereo_model().engine().empty() ? "-" : model.stereo_model().engine(),
                          model.vfm_model().engine().empty() ? "" : ", vfm ",
                          model.vfm_model().engine());
    if (!model.last_error().empty()) {
      absl::StrAppendFormat(&text, "  last_error: %s\n", model.last_error());
    }
  }
  return text;
}

absl::Status RunInfo(const ClientOptions& client) {
  absl::StatusOr<std::unique_ptr<DepthClient>> depth = DepthClient::Create(client);
  if (!depth.ok()) return depth.status();
  absl::StatusOr<v1::ServerInfo> info = (*depth)->GetServerInfo();
  if (!info.ok()) return info.status();
  std::printf("%s", FormatServerInfo(*info).c_str());
  return absl::OkStatus();
}

}  // namespace depth::client::cli
