// A minimal HTTP/1.x client for tests: /metrics of an in-process or child
// server on 127.0.0.1.
#ifndef DEPTH_TESTS_SUPPORT_HTTP_EXCHANGE_H_
#define DEPTH_TESTS_SUPPORT_HTTP_EXCHANGE_H_

#include <arpa/inet.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <string>
#include <thread>
#include <vector>

namespace depth::testing {

// A TCP connection to 127.0.0.1:port; -1 when nothing listens there.
inline int ConnectLoopback(int port) {
  const int fd = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(uint16_t(port));
  inet_pton(AF_INET, "127.0.0.1", &address.sin_addr);
  if (connect(fd, reinterpret_cast<sockaddr*>(&address), sizeof(address)) != 0) {
    close(fd);
    return -1;
  }
  return fd;
}

// Sends the request in `parts`, `gap` apart, and reads the response to the
// end; "" when nothing listens on the port, and what came when the server is
// silent for `timeout`.
inline std::string HttpExchange(int port, const std::vector<std::string>& parts,
                                std::chrono::milliseconds gap = std::chrono::milliseconds(0),
                                std::chrono::milliseconds timeout = std::chrono::seconds(30)) {
  const int fd = ConnectLoopback(port);
  std::string response;
  if (fd >= 0) {
    timeval limit{timeout.count() / 1000, (timeout.count() % 1000) * 1000};
    setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &limit, sizeof(limit));
    setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &limit, sizeof(limit));
    for (const std::string& part : parts) {
      std::this_thread::sleep_for(gap);
      if (send(fd, part.data(), part.size(), MSG_NOSIGNAL) != ssize_t(part.size())) break;
    }
    char chunk[4096];
    for (ssize_t n; (n = recv(fd, chunk, sizeof(chunk), 0)) > 0;) response.append(chunk, size_t(n));
    close(fd);
  }
  return response;
}

inline std::string HttpGet(int port, const std::string& path) {
  return HttpExchange(port, {"GET " + path + " HTTP/1.1\r\nHost: x\r\n\r\n"});
}

// A hostile client of an HTTP endpoint: until destroyed, it sends one byte
// each `gap` on a connection of its own, reconnecting whenever the server
// closes it. With `complete_first` it sends a whole request first and then
// keeps sending (a client that never lets go after its request).
class DrippingClient {
 public:
  DrippingClient(int port, std::chrono::milliseconds gap, bool complete_first = false)
      : thread_([this, port, gap, complete_first] {
          while (!stop_) {
            const int fd = ConnectLoopback(port);
            if (fd < 0) {
              std::this_thread::sleep_for(gap);
              continue;
            }
            connections_++;
            std::string pending =
                complete_first ? "GET /metrics HTTP/1.1\r\nHost: x\r\n\r\n" : "";
            while (!stop_) {
              if (pending.empty()) pending = complete_first ? "x" : "G";
              if (send(fd, pending.data(), 1, MSG_NOSIGNAL) != 1) break;
              pending.erase(0, 1);
              if (pending.empty()) std::this_thread::sleep_for(gap);
            }
            close(fd);
          }
        }) {}
  ~DrippingClient() {
    stop_ = true;
    thread_.join();
  }
  // Connections opened so far.
  int connections() const { return connections_; }

 private:
  std::atomic<bool> stop_{false};
  std::atomic<int> connections_{0};
  std::thread thread_;
};

}  // namespace depth::testing

#endif  // DEPTH_TESTS_SUPPORT_HTTP_EXCHANGE_H_
