#include "server/service/metrics_http_server.h"

#include <chrono>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include <cerrno>

#include "absl/time/clock.h"

#include "server/service/server_metrics.h"
#include "tests/support/http_exchange.h"

namespace depth::server {
namespace {

using testing::HttpExchange;
using testing::HttpGet;

TEST(MetricsHttpServerTest, ServesMetricsAndRefusesOtherPaths) {
  auto server = MetricsHttpServer::Start("127.0.0.1", 0, [] { return std::string("up 1\n"); });
  ASSERT_TRUE(server.ok()) << server.status();
  ASSERT_GT((*server)->port(), 0);
  const std::string ok = HttpGet((*server)->port(), "/metrics");
  EXPECT_EQ(ok.rfind("HTTP/1.0 200 OK", 0), 0u) << ok;
  EXPECT_NE(ok.find("\r\n\r\nup 1\n"), std::string::npos);
  EXPECT_EQ(HttpGet((*server)->port(), "/").rfind("HTTP/1.0 404", 0), 0u);
}

// The whole head is read before answering: a reply sent while request bytes
// are still unread ends in a reset that can discard it.
TEST(MetricsHttpServerTest, AnswersARequestHeadSentInPieces) {
  auto server = MetricsHttpServer::Start("127.0.0.1", 0, [] { return std::string("up 1\n"); });
  ASSERT_TRUE(server.ok()) << server.status();
  const std::string response =
      HttpExchange((*server)->port(), {"GET /metrics HTTP/1.1\r\n", "Host: x\r\n", "Accept: */*\r\n\r\n"},
               std::chrono::milliseconds(100));
  EXPECT_EQ(response.rfind("HTTP/1.0 200 OK", 0), 0u) << response;
  EXPECT_NE(response.find("\r\n\r\nup 1\n"), std::string::npos) << response;
}

TEST(MetricsHttpServerTest, ServerMetricsAreScrapeable) {
  ServerMetrics metrics;
  metrics.RecordRequest("EstimateStereo", absl::StatusCode::kOk, 0.02);
  metrics.OnBatch("stereo", 3);
  absl::StatusOr<int> port = metrics.StartExposer("127.0.0.1", 0);
  ASSERT_TRUE(port.ok()) << port.status();
  const std::string body = HttpGet(*port, "/metrics");
  EXPECT_NE(body.find("depth_requests_total{code=\"OK\",model=\"\",priority=\"normal\",rpc=\"EstimateStereo\"} 1"),
            std::string::npos)
      << body;
  EXPECT_NE(body.find("depth_batch_size_sum{pool=\"stereo\"} 3"), std::string::npos);
}

TEST(MetricsHttpServerTest, ABusyPortIsAClearError) {
  auto first = MetricsHttpServer::Start("127.0.0.1", 0, [] { return std::string(); });
  ASSERT_TRUE(first.ok());
  auto second = MetricsHttpServer::Start("127.0.0.1", (*first)->port(), [] { return std::string(); });
  ASSERT_FALSE(second.ok());
  EXPECT_NE(second.status().message().find("cannot serve metrics"), std::string::npos);
}

MetricsHttpServer::Options Quick(int max_connections = 16) {
  MetricsHttpServer::Options options;
  options.max_connections = max_connections;
  options.connection_timeout = absl::Milliseconds(500);
  return options;
}

// Reads until the server closes; false when it is still silent after `wait`.
bool ClosedWithin(int fd, std::chrono::milliseconds wait) {
  timeval limit{wait.count() / 1000, (wait.count() % 1000) * 1000};
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &limit, sizeof(limit));
  char chunk[4096];
  while (true) {
    const ssize_t n = recv(fd, chunk, sizeof(chunk), 0);
    if (n == 0 || (n < 0 && errno == ECONNRESET)) return true;
    if (n < 0) return false;
  }
}

// Several connections are served at once: clients holding connections open
// (one dripping its request, one sending after its request) do not delay a
// scrape.
TEST(MetricsHttpServerTest, ClientsHoldingConnectionsDoNotDelayAScrape) {
  MetricsHttpServer::Options options;
  options.connection_timeout = absl::Seconds(30);
  auto server =
      MetricsHttpServer::Start("127.0.0.1", 0, [] { return std::string("up 1\n"); }, options);
  ASSERT_TRUE(server.ok()) << server.status();
  testing::DrippingClient dripping((*server)->port(), std::chrono::milliseconds(50));
  testing::DrippingClient after_request((*server)->port(), std::chrono::milliseconds(50), true);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  for (int i = 0; i < 3; ++i) {
    const auto start = std::chrono::steady_clock::now();
    const std::string ok = HttpExchange((*server)->port(), {"GET /metrics HTTP/1.1\r\n\r\n"},
                                        {}, std::chrono::seconds(5));
    EXPECT_NE(ok.find("\r\n\r\nup 1\n"), std::string::npos) << ok;
    EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(2));
  }
  EXPECT_EQ(dripping.connections(), 1);
  EXPECT_EQ(after_request.connections(), 1);
}

// The deadline covers a connection's whole life: a request never completed,
// and a client that keeps sending after its answer, are both let go.
TEST(MetricsHttpServerTest, EachConnectionIsClosedAtItsDeadline) {
  auto server =
      MetricsHttpServer::Start("127.0.0.1", 0, [] { return std::string("up 1\n"); }, Quick());
  ASSERT_TRUE(server.ok()) << server.status();
  const int silent = testing::ConnectLoopback((*server)->port());
  ASSERT_GE(silent, 0);
  ASSERT_EQ(send(silent, "GET /met", 8, MSG_NOSIGNAL), 8);
  EXPECT_TRUE(ClosedWithin(silent, std::chrono::seconds(3)));
  close(silent);

  const int talker = testing::ConnectLoopback((*server)->port());
  ASSERT_GE(talker, 0);
  const std::string request = "GET /metrics HTTP/1.1\r\n\r\n";
  ASSERT_EQ(send(talker, request.data(), request.size(), MSG_NOSIGNAL), ssize_t(request.size()));
  const auto start = std::chrono::steady_clock::now();
  bool closed = false;
  std::string answer;
  while (!closed && std::chrono::steady_clock::now() - start < std::chrono::seconds(5)) {
    if (send(talker, "x", 1, MSG_NOSIGNAL) != 1) {
      closed = true;
      break;
    }
    char chunk[4096];
    const ssize_t n = recv(talker, chunk, sizeof(chunk), MSG_DONTWAIT);
    if (n > 0) answer.append(chunk, size_t(n));
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  close(talker);
  EXPECT_TRUE(closed);
  EXPECT_EQ(answer.rfind("HTTP/1.0 200 OK", 0), 0u) << answer;
}

// Beyond max_connections a new connection closes the oldest.
TEST(MetricsHttpServerTest, ANewConnectionBeyondTheCapClosesTheOldest) {
  MetricsHttpServer::Options options = Quick(2);
  options.connection_timeout = absl::Seconds(30);
  auto server =
      MetricsHttpServer::Start("127.0.0.1", 0, [] { return std::string("up 1\n"); }, options);
  ASSERT_TRUE(server.ok()) << server.status();
  const int oldest = testing::ConnectLoopback((*server)->port());
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  const int second = testing::ConnectLoopback((*server)->port());
  ASSERT_GE(oldest, 0);
  ASSERT_GE(second, 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  const std::string ok = HttpExchange((*server)->port(), {"GET /metrics HTTP/1.1\r\n\r\n"}, {},
                                      std::chrono::seconds(5));
  EXPECT_NE(ok.find("\r\n\r\nup 1\n"), std::string::npos) << ok;
  EXPECT_TRUE(ClosedWithin(oldest, std::chrono::seconds(2)));
  EXPECT_FALSE(ClosedWithin(second, std::chrono::milliseconds(200)));
  close(oldest);
  close(second);
}

TEST(MetricsHttpServerTest, AnOverlongHeadIsRefused) {
  MetricsHttpServer::Options options = Quick();
  options.max_head_bytes = 64;
  auto server =
      MetricsHttpServer::Start("127.0.0.1", 0, [] { return std::string("up 1\n"); }, options);
  ASSERT_TRUE(server.ok()) << server.status();
  const std::string refused = HttpExchange(
      (*server)->port(), {"GET /metrics HTTP/1.1\r\nX: " + std::string(100, 'a')}, {},
      std::chrono::seconds(5));
  EXPECT_EQ(refused.rfind("HTTP/1.0 431", 0), 0u) << refused;
}

// Stop does not wait for a client that holds its connection.
TEST(MetricsHttpServerTest, StopEndsHeldConnectionsByItsDeadline) {
  MetricsHttpServer::Options options;
  options.connection_timeout = absl::Seconds(60);
  auto server =
      MetricsHttpServer::Start("127.0.0.1", 0, [] { return std::string("up 1\n"); }, options);
  ASSERT_TRUE(server.ok()) << server.status();
  testing::DrippingClient dripping((*server)->port(), std::chrono::milliseconds(20));
  testing::DrippingClient after_request((*server)->port(), std::chrono::milliseconds(20), true);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  const absl::Time start = absl::Now();
  (*server)->Stop(start + absl::Milliseconds(300));
  EXPECT_LT(absl::Now() - start, absl::Seconds(1));
  EXPECT_EQ(HttpGet((*server)->port(), "/metrics"), "");
}

TEST(MetricsHttpServerTest, OptionsOutOfRangeAreRefused) {
  MetricsHttpServer::Options options;
  options.max_connections = 0;
  EXPECT_EQ(MetricsHttpServer::Start("127.0.0.1", 0, [] { return std::string(); }, options)
                .status()
                .code(),
            absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace depth::server
