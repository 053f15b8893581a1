#include "server/service/metrics_http_server.h"

#include <chrono>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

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

}  // namespace
}  // namespace depth::server
