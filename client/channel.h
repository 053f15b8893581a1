// Building the gRPC channel described by ClientOptions.
#ifndef DEPTH_CLIENT_CHANNEL_H_
#define DEPTH_CLIENT_CHANNEL_H_

#include <memory>
#include <string>

#include <grpcpp/channel.h>

#include "absl/status/statusor.h"
#include "client/client_options.h"

namespace depth::client {

// The service config: round_robin over every resolved address and, when
// options.max_attempts > 1, a retry policy for UNAVAILABLE on DepthService.
std::string ServiceConfigJson(const RetryOptions& options);

// Creates the channel without connecting (connection happens on the first call).
// Errors: INVALID_ARGUMENT for an empty target or half of a client key pair,
// NOT_FOUND when a TLS file cannot be read.
absl::StatusOr<std::shared_ptr<grpc::Channel>> CreateChannel(
    const ClientOptions& options);

}  // namespace depth::client

#endif  // DEPTH_CLIENT_CHANNEL_H_
