// Converting gRPC call results into absl::Status.
#ifndef DEPTH_CLIENT_GRPC_STATUS_H_
#define DEPTH_CLIENT_GRPC_STATUS_H_

#include <string>

#include <grpcpp/support/status.h>

#include "absl/status/status.h"

namespace depth::client {

// Same code; the message is prefixed with the server address so that errors
// of unreachable or rejecting servers say which server it was.
absl::Status FromGrpcStatus(const grpc::Status& status, const std::string& target);

}  // namespace depth::client

#endif  // DEPTH_CLIENT_GRPC_STATUS_H_
