// A minimal HTTP/1.0 endpoint serving GET /metrics for Prometheus scrapes,
// built so that no client can hold it: one thread polls every connection
// without blocking, each connection has a deadline for its whole life
// (request head, response, close), a new connection beyond the cap closes the
// oldest, and Stop ends everything by its deadline.
//
// Why not prometheus-cpp's own exposer: civetweb (Debian's build) starts every
// thread with a 100 KiB stack, and glibc puts the process's static TLS in each
// thread's stack; this process's static TLS is about 106 KiB (OpenBLAS 60,
// glog 30, libtorch_cpu 10 ...), so civetweb cannot start a thread and the
// Exposer's constructor throws (see notes/issue26.md for the check).
#ifndef DEPTH_SERVER_SERVICE_METRICS_HTTP_SERVER_H_
#define DEPTH_SERVER_SERVICE_METRICS_HTTP_SERVER_H_

#include <cstddef>
#include <functional>
#include <memory>
#include <string>
#include <thread>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"

namespace depth::server {

class MetricsHttpServer {
 public:
  struct Options {
    // Connections served at once; a new one beyond it closes the oldest (a
    // scrape takes milliseconds, so the oldest is the one holding on).
    int max_connections = 16;
    // A connection's whole life: reading its request head, writing the
    // response and waiting for the client to close. Prometheus's default
    // scrape timeout is 10 s.
    absl::Duration connection_timeout = absl::Seconds(10);
    // Longest request head; a longer one is answered 431 and closed.
    size_t max_head_bytes = 8192;
  };

  // Binds host:port (port 0 picks one) and serves `render()` on /metrics
  // until stopped. UNAVAILABLE when the address cannot be bound,
  // INVALID_ARGUMENT for options out of range. `render` runs on the
  // server's thread and must not block.
  static absl::StatusOr<std::unique_ptr<MetricsHttpServer>> Start(
      const std::string& host, int port, std::function<std::string()> render,
      const Options& options);
  static absl::StatusOr<std::unique_ptr<MetricsHttpServer>> Start(
      const std::string& host, int port, std::function<std::string()> render) {
    return Start(host, port, std::move(render), Options());
  }
  // Stop(now).
  ~MetricsHttpServer();

  int port() const { return port_; }

  // Stops accepting and closes connections still reading their request or
  // already answered; responses being written get until `deadline` (and
  // their own deadline), and new connections are refused. Blocks until the thread has
  // ended; later calls do nothing. Not from two threads at once.
  void Stop(absl::Time deadline);

 private:
  struct Connection;
  MetricsHttpServer(int listen_fd, int wake_fd, int port, std::function<std::string()> render,
                    const Options& options);
  void Serve();

  // Closed by Stop, so that connections are refused from then on.
  int listen_fd_;
  // An eventfd that wakes the thread's poll for Stop.
  const int wake_fd_;
  const int port_;
  const std::function<std::string()> render_;
  const Options options_;
  absl::Mutex mu_;
  bool stopping_ ABSL_GUARDED_BY(mu_) = false;
  absl::Time stop_deadline_ ABSL_GUARDED_BY(mu_);
  std::thread thread_;
};

}  // namespace depth::server

#endif  // DEPTH_SERVER_SERVICE_METRICS_HTTP_SERVER_H_
