#include "server/service/metrics_http_server.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <deque>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"

namespace depth::server {
namespace {

std::string Response(const char* status, const char* type, const std::string& body) {
  return absl::StrCat("HTTP/1.0 ", status, "\r\nContent-Type: ", type,
                      "\r\nContent-Length: ", body.size(), "\r\nConnection: close\r\n\r\n", body);
}

bool WouldBlock() { return errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR; }

}  // namespace

struct MetricsHttpServer::Connection {
  enum class State {
    kReading,    // the request head
    kWriting,    // the response
    kLingering,  // response sent and FIN sent: reading until the client closes, so that
                 // unread request bytes do not turn the close into a reset that can
                 // discard the response before the client reads it
  };
  int fd = -1;
  absl::Time deadline;
  State state = State::kReading;
  std::string head;
  std::string response;
  size_t sent = 0;

  void Close() {
    if (fd >= 0) close(fd);
    fd = -1;
  }
};

absl::StatusOr<std::unique_ptr<MetricsHttpServer>> MetricsHttpServer::Start(
    const std::string& host, int port, std::function<std::string()> render,
    const Options& options) {
  if (options.max_connections < 1) {
    return absl::InvalidArgumentError("metrics max_connections must be >= 1");
  }
  if (options.connection_timeout <= absl::ZeroDuration()) {
    return absl::InvalidArgumentError("metrics connection_timeout must be > 0");
  }
  if (options.max_head_bytes < 16) {
    return absl::InvalidArgumentError("metrics max_head_bytes must be >= 16");
  }
  const std::string where = absl::StrCat(host, ":", port);
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_PASSIVE;
  addrinfo* found = nullptr;
  if (getaddrinfo(host.c_str(), std::to_string(port).c_str(), &hints, &found) != 0 || !found) {
    return absl::UnavailableError(absl::StrCat("cannot serve metrics on ", where, ": unknown host"));
  }
  const int fd = socket(found->ai_family, found->ai_socktype | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  const int one = 1;
  if (fd >= 0) setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof(one));
  const bool bound =
      fd >= 0 && bind(fd, found->ai_addr, found->ai_addrlen) == 0 && listen(fd, 64) == 0;
  freeaddrinfo(found);
  if (!bound) {
    const std::string reason = std::strerror(errno);
    if (fd >= 0) close(fd);
    return absl::UnavailableError(absl::StrCat("cannot serve metrics on ", where, ": ", reason));
  }
  const int wake = eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
  if (wake < 0) {
    const std::string reason = std::strerror(errno);
    close(fd);
    return absl::UnavailableError(absl::StrCat("cannot serve metrics on ", where, ": ", reason));
  }
  sockaddr_storage address{};
  socklen_t length = sizeof(address);
  getsockname(fd, reinterpret_cast<sockaddr*>(&address), &length);
  const int bound_port = ntohs(address.ss_family == AF_INET6
                                   ? reinterpret_cast<sockaddr_in6*>(&address)->sin6_port
                                   : reinterpret_cast<sockaddr_in*>(&address)->sin_port);
  return std::unique_ptr<MetricsHttpServer>(
      new MetricsHttpServer(fd, wake, bound_port, std::move(render), options));
}

MetricsHttpServer::MetricsHttpServer(int listen_fd, int wake_fd, int port,
                                     std::function<std::string()> render, const Options& options)
    : listen_fd_(listen_fd),
      wake_fd_(wake_fd),
      port_(port),
      render_(std::move(render)),
      options_(options),
      thread_([this] { Serve(); }) {}

MetricsHttpServer::~MetricsHttpServer() {
  Stop(absl::Now());
  close(wake_fd_);
}

void MetricsHttpServer::Stop(absl::Time deadline) {
  {
    absl::MutexLock lock(&mu_);
    if (!stopping_) stop_deadline_ = deadline;
    stopping_ = true;
  }
  const uint64_t one = 1;
  (void)!write(wake_fd_, &one, sizeof(one));
  if (thread_.joinable()) thread_.join();
  if (listen_fd_ >= 0) close(listen_fd_);
  listen_fd_ = -1;
}

void MetricsHttpServer::Serve() {
  using State = Connection::State;
  // In accept order: the front is the oldest.
  std::deque<Connection> connections;
  std::vector<pollfd> polled;

  // Reads what the socket has; false when the connection is to be closed.
  const auto read_some = [](Connection& c, size_t limit) {
    char chunk[4096];
    while (true) {
      const ssize_t n = recv(c.fd, chunk, sizeof(chunk), 0);
      if (n == 0) return false;
      if (n < 0) return WouldBlock();
      if (c.state == State::kReading) {
        c.head.append(chunk, size_t(n));
        if (c.head.find("\r\n\r\n") != std::string::npos || c.head.size() > limit) return true;
      }
    }
  };
  const auto write_some = [](Connection& c) {
    while (c.sent < c.response.size()) {
      const ssize_t n =
          send(c.fd, c.response.data() + c.sent, c.response.size() - c.sent, MSG_NOSIGNAL);
      if (n < 0) return WouldBlock();
      c.sent += size_t(n);
    }
    shutdown(c.fd, SHUT_WR);
    c.state = State::kLingering;
    return true;
  };
  const auto answer = [this](Connection& c) {
    if (c.head.find("\r\n\r\n") == std::string::npos) {
      c.response = Response("431 Request Header Fields Too Large", "text/plain",
                            "request head too large\n");
    } else if (absl::StartsWith(c.head, "GET /metrics ") ||
               absl::StartsWith(c.head, "GET /metrics?")) {
      c.response = Response("200 OK", "text/plain; version=0.0.4; charset=utf-8", render_());
    } else {
      c.response = Response("404 Not Found", "text/plain", "see /metrics\n");
    }
    c.head.clear();
    c.state = State::kWriting;
  };

  while (true) {
    bool stopping;
    absl::Time stop_deadline;
    {
      absl::MutexLock lock(&mu_);
      stopping = stopping_;
      stop_deadline = stop_deadline_;
    }
    const absl::Time now = absl::Now();
    // Past its deadline, or stopping: a request not read yet is never answered,
    // a response being sent gets until the stop's deadline, and one sent is
    // not waited for (its client has sent its whole head, so the close is a
    // FIN, unless it kept sending).
    for (Connection& c : connections) {
      if (now >= c.deadline ||
          (stopping && (c.state != State::kWriting || now >= stop_deadline))) {
        c.Close();
      }
    }
    connections.erase(std::remove_if(connections.begin(), connections.end(),
                                     [](const Connection& c) { return c.fd < 0; }),
                      connections.end());
    if (stopping && connections.empty()) return;

    absl::Time wake_at = stopping ? stop_deadline : absl::InfiniteFuture();
    polled.clear();
    polled.push_back({wake_fd_, POLLIN, 0});
    polled.push_back({stopping ? -1 : listen_fd_, POLLIN, 0});
    for (const Connection& c : connections) {
      polled.push_back({c.fd, short(c.state == State::kWriting ? POLLOUT : POLLIN), 0});
      wake_at = std::min(wake_at, c.deadline);
    }
    int timeout_ms = -1;
    if (wake_at != absl::InfiniteFuture()) {
      timeout_ms = int(std::clamp<int64_t>(
          absl::ToInt64Milliseconds(absl::Ceil(wake_at - now, absl::Milliseconds(1))), 0,
          60 * 1000));
    }
    if (poll(polled.data(), polled.size(), timeout_ms) < 0 && errno != EINTR) return;

    if (polled[0].revents != 0) {
      uint64_t ignored;
      (void)!read(wake_fd_, &ignored, sizeof(ignored));
    }
    for (size_t i = 0; i < connections.size(); ++i) {
      Connection& c = connections[i];
      if (polled[i + 2].revents == 0) continue;
      bool keep = true;
      if (c.state == State::kWriting) {
        keep = write_some(c);
      } else {
        keep = read_some(c, options_.max_head_bytes);
        if (keep && c.state == State::kReading &&
            (c.head.find("\r\n\r\n") != std::string::npos ||
             c.head.size() > options_.max_head_bytes)) {
          answer(c);
          keep = write_some(c);
        }
      }
      if (!keep) c.Close();
    }
    if (polled[1].revents != 0) {
      while (true) {
        const int fd = accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC | SOCK_NONBLOCK);
        if (fd < 0) break;
        // The oldest live connection makes room.
        size_t live = 0;
        for (const Connection& c : connections) live += c.fd >= 0;
        if (live >= size_t(options_.max_connections)) {
          for (Connection& c : connections) {
            if (c.fd >= 0) {
              c.Close();
              break;
            }
          }
        }
        Connection added;
        added.fd = fd;
        added.deadline = absl::Now() + options_.connection_timeout;
        connections.push_back(std::move(added));
      }
    }
  }
}

}  // namespace depth::server
