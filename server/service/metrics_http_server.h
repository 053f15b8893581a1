// A minimal HTTP/1.0 endpoint serving GET /metrics for Prometheus scrapes.
// prometheus-cpp's own exposer (civetweb) starts its threads with a 100 KiB
// stack, which cannot hold LibTorch's static thread-local storage, so thread
// creation fails in this process; one plain thread with a normal stack does
// the job. Scrapes are served one at a time.
#ifndef DEPTH_SERVER_SERVICE_METRICS_HTTP_SERVER_H_
#define DEPTH_SERVER_SERVICE_METRICS_HTTP_SERVER_H_

#include <atomic>
#include <functional>
#include <memory>
#include <string>
#include <thread>

#include "absl/status/statusor.h"

namespace depth::server {

class MetricsHttpServer {
 public:
  // Binds host:port (port 0 picks one) and serves `render()` on /metrics
  // until destroyed. UNAVAILABLE when the address cannot be bound.
  static absl::StatusOr<std::unique_ptr<MetricsHttpServer>> Start(
      const std::string& host, int port, std::function<std::string()> render);
  ~MetricsHttpServer();

  int port() const { return port_; }

 private:
  MetricsHttpServer(int fd, int port, std::function<std::string()> render);
  void Serve();
  void Answer(int connection) const;

  const int listen_fd_;
  const int port_;
  const std::function<std::string()> render_;
  std::atomic<bool> stopping_{false};
  std::thread thread_;
};

}  // namespace depth::server

#endif  // DEPTH_SERVER_SERVICE_METRICS_HTTP_SERVER_H_
