// `depthctl health` and `depthctl info`.
#ifndef DEPTH_CLIENT_CLI_SERVER_COMMANDS_H_
#define DEPTH_CLIENT_CLI_SERVER_COMMANDS_H_

#include <string>

#include "absl/status/status.h"
#include "client/client_options.h"
#include "depth/v1/depth_service.pb.h"

namespace depth::client::cli {

// Prints the serving status name. UNAVAILABLE (naming the server) unless it
// is SERVING, so that the exit code tells health checks the answer.
absl::Status RunHealth(const ClientOptions& client, const std::string& service);

// Prints GetServerInfo as indented "key: value" lines.
absl::Status RunInfo(const ClientOptions& client);

// The text RunInfo prints.
std::string FormatServerInfo(const v1::ServerInfo& info);

}  // namespace depth::client::cli

#endif  // DEPTH_CLIENT_CLI_SERVER_COMMANDS_H_
