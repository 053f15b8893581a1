#include "client/grpc_status.h"

#include "absl/strings/str_cat.h"

namespace depth::client {

absl::Status FromGrpcStatus(const grpc::Status& status, const std::string& target) {
  if (status.ok()) return absl::OkStatus();
  // grpc::StatusCode and absl::StatusCode share their numeric values.
  return absl::Status(static_cast<absl::StatusCode>(status.error_code()),
                      absl::StrCat("server ", target, ": ", status.error_message()));
}

}  // namespace depth::client
