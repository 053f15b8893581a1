// The ports a depth_server child process listens on, from its start line
// "listening on port P (metrics port M)".
#ifndef DEPTH_TESTS_SUPPORT_DEPTH_SERVER_PORTS_H_
#define DEPTH_TESTS_SUPPORT_DEPTH_SERVER_PORTS_H_

#include <chrono>
#include <cstdio>
#include <optional>

#include "tests/support/subprocess.h"

namespace depth::testing {

struct ServerPorts {
  int grpc = 0;
  int metrics = 0;  // 0 when /metrics is off
};

// nullopt when the line does not come within `timeout` (or the server ends).
inline std::optional<ServerPorts> WaitForServerPorts(Subprocess& server,
                                                     std::chrono::seconds timeout) {
  const std::optional<std::string> line =
      server.WaitForLine("listening on port [0-9]+ \\(metrics port [0-9]+\\)", timeout);
  ServerPorts ports;
  if (!line || std::sscanf(line->c_str(), "listening on port %d (metrics port %d)", &ports.grpc,
                           &ports.metrics) != 2) {
    return std::nullopt;
  }
  return ports;
}

}  // namespace depth::testing

#endif  // DEPTH_TESTS_SUPPORT_DEPTH_SERVER_PORTS_H_
