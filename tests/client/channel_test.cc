#include "client/channel.h"

#include <gtest/gtest.h>

namespace depth::client {
namespace {

TEST(ServiceConfigTest, BalancesRoundRobinAndRetriesUnavailable) {
  RetryOptions retry;
  retry.max_attempts = 4;
  retry.initial_backoff_ms = 50;
  retry.max_backoff_ms = 1500;
  const std::string json = ServiceConfigJson(retry);
  EXPECT_NE(json.find(R"("loadBalancingConfig":[{"round_robin":{}}])"), std::string::npos);
  EXPECT_NE(json.find(R"("service":"depth.v1.DepthService")"), std::string::npos);
  EXPECT_NE(json.find(R"("maxAttempts":4)"), std::string::npos);
  EXPECT_NE(json.find(R"("initialBackoff":"0.050s")"), std::string::npos);
  EXPECT_NE(json.find(R"("maxBackoff":"1.500s")"), std::string::npos);
  EXPECT_NE(json.find(R"("retryableStatusCodes":["UNAVAILABLE"])"), std::string::npos);
}

TEST(ServiceConfigTest, OneAttemptHasNoRetryPolicy) {
  RetryOptions retry;
  retry.max_attempts = 1;
  EXPECT_EQ(ServiceConfigJson(retry).find("retryPolicy"), std::string::npos);
}

TEST(CreateChannelTest, RejectsIncompleteOptions) {
  EXPECT_EQ(CreateChannel(ClientOptions()).status().code(), absl::StatusCode::kInvalidArgument);

  ClientOptions half_key;
  half_key.target = "localhost:1";
  half_key.tls.enabled = true;
  half_key.tls.cert_chain_path = "/tmp/cert.pem";
  EXPECT_EQ(CreateChannel(half_key).status().code(), absl::StatusCode::kInvalidArgument);

  ClientOptions missing_ca;
  missing_ca.target = "localhost:1";
  missing_ca.tls.enabled = true;
  missing_ca.tls.root_certs_path = "/no/ca.pem";
  absl::StatusOr<std::shared_ptr<grpc::Channel>> channel = CreateChannel(missing_ca);
  EXPECT_EQ(channel.status().code(), absl::StatusCode::kNotFound);
  EXPECT_NE(channel.status().message().find("/no/ca.pem"), std::string::npos);
}

TEST(CreateChannelTest, AcceptsMultiAddressTargets) {
  ClientOptions options;
  options.target = "ipv4:127.0.0.1:1,127.0.0.1:2";
  options.keepalive_time_ms = 10000;
  EXPECT_TRUE(CreateChannel(options).ok());
}

}  // namespace
}  // namespace depth::client
