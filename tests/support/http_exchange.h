// A minimal HTTP/1.x client for tests: /metrics of an in-process or child
// server on 127.0.0.1.
#ifndef DEPTH_TESTS_SUPPORT_HTTP_EXCHANGE_H_
#define DEPTH_TESTS_SUPPORT_HTTP_EXCHANGE_H_

#include <arpa/inet.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <string>
#include <thread>
#include <vector>

namespace depth::testing {

// Sends the request in `parts`, `gap` apart, and reads the response to the
// end; "" when nothing listens on the port.
inline std::string HttpExchange(int port, const std::vector<std::string>& parts,
                                std::chrono::milliseconds gap = std::chrono::milliseconds(0)) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(uint16_t(port));
  inet_pton(AF_INET, "127.0.0.1", &address.sin_addr);
  std::string response;
  if (connect(fd, reinterpret_cast<sockaddr*>(&address), sizeof(address)) == 0) {
    for (const std::string& part : parts) {
      std::this_thread::sleep_for(gap);
      if (send(fd, part.data(), part.size(), MSG_NOSIGNAL) != ssize_t(part.size())) break;
    }
    char chunk[4096];
    for (ssize_t n; (n = recv(fd, chunk, sizeof(chunk), 0)) > 0;) response.append(chunk, size_t(n));
  }
  close(fd);
  return response;
}

inline std::string HttpGet(int port, const std::string& path) {
  return HttpExchange(port, {"GET " + path + " HTTP/1.1\r\nHost: x\r\n\r\n"});
}

}  // namespace depth::testing

#endif  // DEPTH_TESTS_SUPPORT_HTTP_EXCHANGE_H_
