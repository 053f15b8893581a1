// Settings of the channel a DepthClient talks through.
#ifndef DEPTH_CLIENT_CLIENT_OPTIONS_H_
#define DEPTH_CLIENT_CLIENT_OPTIONS_H_

#include <cstdint>
#include <string>

namespace depth::client {

// Transport security. Off unless `enabled`; paths name PEM files.
struct TlsOptions {
  bool enabled = false;
  // CA bundle that signs the server certificate; "" = gRPC's default roots.
  std::string root_certs_path;
  // Both or none: the client certificate chain and its key, for mutual TLS.
  std::string cert_chain_path;
  std::string private_key_path;
  // Name checked against the server certificate instead of the target host
  // (tests, or addressing a server by IP); "" = the target host.
  std::string server_name_override;
};

// Transparent retries of calls that fail with UNAVAILABLE (server restarting,
// connection refused), through the channel's service-config retry policy.
struct RetryOptions {
  // Attempts per call including the first; 1 disables retries.
  int max_attempts = 3;
  int initial_backoff_ms = 100;
  int max_backoff_ms = 2000;
  double backoff_multiplier = 2.0;
};

struct ClientOptions {
  // "host:port", "ipv4:h1:p1,h2:p2" or "dns:///name:port"; several addresses
  // are balanced round robin.
  std::string target;
  // Deadline of each unary call; 0 = none. Streams are not bounded by it.
  int64_t deadline_ms = 30000;
  // How long a stream that lost its server keeps trying to resume on a new
  // call (stereo_stream.h), waiting between tries as `retry`'s backoff says
  // (with jitter), before it fails with the last status; 0 = no resuming.
  int64_t reconnect_timeout_ms = 30000;
  // A float32 1080p map is 8 MB, over gRPC's 4 MiB default.
  int max_send_message_bytes = 64 << 20;
  int max_receive_message_bytes = 64 << 20;
  // HTTP/2 keepalive pings while the channel is idle; 0 = off.
  int keepalive_time_ms = 0;
  // How long an unanswered ping waits before the connection is closed.
  int keepalive_timeout_ms = 20000;
  // Sent as "authorization: Bearer <token>" on every call; "" = none.
  std::string bearer_token;
  // Sent as "depth-client-id" on every call: the server shares its queues
  // fairly between callers, and without tokens it tells them apart by this
  // id (at most 128 characters), else by their address; "" = none.
  std::string client_id;
  TlsOptions tls;
  RetryOptions retry;
};

}  // namespace depth::client

#endif  // DEPTH_CLIENT_CLIENT_OPTIONS_H_
