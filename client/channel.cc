#include "client/channel.h"

#include <grpcpp/create_channel.h>
#include <grpcpp/security/credentials.h>
#include <grpcpp/support/channel_arguments.h>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client/file_bytes.h"

namespace depth::client {
namespace {

// Durations in service configs are decimal seconds with an "s" suffix.
std::string Seconds(int ms) { return absl::StrFormat("%.3fs", ms / 1000.0); }

absl::StatusOr<std::shared_ptr<grpc::ChannelCredentials>> Credentials(
    const TlsOptions& tls) {
  if (!tls.enabled) return grpc::InsecureChannelCredentials();
  if (tls.cert_chain_path.empty() != tls.private_key_path.empty()) {
    return absl::InvalidArgumentError(
        "mutual TLS needs both a client certificate and its private key");
  }
  grpc::SslCredentialsOptions ssl;
  if (!tls.root_certs_path.empty()) {
    absl::StatusOr<std::string> roots = ReadFileBytes(tls.root_certs_path);
    if (!roots.ok()) return roots.status();
    ssl.pem_root_certs = *std::move(roots);
  }
  if (!tls.cert_chain_path.empty()) {
    absl::StatusOr<std::string> chain = ReadFileBytes(tls.cert_chain_path);
    if (!chain.ok()) return chain.status();
    absl::StatusOr<std::string> key = ReadFileBytes(tls.private_key_path);
    if (!key.ok()) return key.status();
    ssl.pem_cert_chain = *std::move(chain);
    ssl.pem_private_key = *std::move(key);
  }
  return grpc::SslCredentials(ssl);
}

}  // namespace

std::string ServiceConfigJson(const RetryOptions& options) {
  std::string method_config;
  if (options.max_attempts > 1) {
    method_config = absl::StrFormat(
        R"(,"methodConfig":[{"name":[{"service":"depth.v1.DepthService"}],)"
        R"("retryPolicy":{"maxAttempts":%d,"initialBackoff":"%s",)"
        R"("maxBackoff":"%s","backoffMultiplier":%g,)"
        R"("retryableStatusCodes":["UNAVAILABLE"]}}])",
        options.max_attempts, Seconds(options.initial_backoff_ms),
        Seconds(options.max_backoff_ms), options.backoff_multiplier);
  }
  return absl::StrCat(R"({"loadBalancingConfig":[{"round_robin":{}}])",
                      method_config, "}");
}

absl::StatusOr<std::shared_ptr<grpc::Channel>> CreateChannel(
    const ClientOptions& options) {
  if (options.target.empty()) {
    return absl::InvalidArgumentError("no server address given");
  }
  absl::StatusOr<std::shared_ptr<grpc::ChannelCredentials>> credentials =
      Credentials(options.tls);
  if (!credentials.ok()) return credentials.status();

  grpc::ChannelArguments args;
  args.SetMaxSendMessageSize(options.max_send_message_bytes);
  args.SetMaxReceiveMessageSize(options.max_receive_message_bytes);
  // A request is retried only while it is still buffered whole: buffer up to
  // the largest request we may send, not gRPC's 256 KiB default.
  args.SetInt(GRPC_ARG_PER_RPC_RETRY_BUFFER_SIZE, options.max_send_message_bytes);
  args.SetServiceConfigJSON(ServiceConfigJson(options.retry));
  if (options.keepalive_time_ms > 0) {
    args.SetInt(GRPC_ARG_KEEPALIVE_TIME_MS, options.keepalive_time_ms);
    args.SetInt(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, options.keepalive_timeout_ms);
    args.SetInt(GRPC_ARG_KEEPALIVE_PERMIT_WITHOUT_CALLS, 1);
  }
  if (!options.tls.server_name_override.empty()) {
    args.SetSslTargetNameOverride(options.tls.server_name_override);
  }
  return grpc::CreateCustomChannel(options.target, *credentials, args);
}

}  // namespace depth::client
