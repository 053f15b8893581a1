#include "client/depth_client.h"

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "absl/strings/str_cat.h"
#include "tests/client/fake_depth_service.h"

namespace depth::client {
namespace {

using testing::FakeDepthService;
using testing::FakeServer;

constexpr int kWidth = 40;
constexpr int kHeight = 24;

cv::Mat Image(int seed) {
  cv::Mat image(kHeight, kWidth, CV_8UC3);
  cv::randu(image, cv::Scalar::all(seed), cv::Scalar::all(255));
  return image;
}

double MaxDiff(const cv::Mat& a, const cv::Mat& b) { return cv::norm(a, b, cv::NORM_INF); }

std::unique_ptr<DepthClient> Connect(const std::string& target, ClientOptions options = {}) {
  options.target = target;
  absl::StatusOr<std::unique_ptr<DepthClient>> client = DepthClient::Create(options);
  EXPECT_TRUE(client.ok()) << client.status();
  return *std::move(client);
}

class DepthClientTest : public ::testing::Test {
 protected:
  StereoFrame Frame(const std::string& tag) {
    absl::StatusOr<StereoFrame> frame = StereoFrameFromMats(Image(1), Image(2));
    EXPECT_TRUE(frame.ok());
    frame->tag = tag;
    return *frame;
  }

  FakeServer server_;
  std::unique_ptr<DepthClient> client_ = Connect(server_.address());
};

TEST_F(DepthClientTest, EstimateStereoReturnsDefaultMapsAsFloat) {
  absl::StatusOr<StereoResult> result = client_->EstimateStereo(Image(1), Image(2));
  ASSERT_TRUE(result.ok()) << result.status();
  ASSERT_EQ(result->disparity.type(), CV_32FC1);
  EXPECT_EQ(MaxDiff(result->disparity, FakeDepthService::Disparity(kWidth, kHeight)), 0.0);
  EXPECT_EQ(MaxDiff(result->confidence, FakeDepthService::Confidence(kWidth, kHeight)), 0.0);
  EXPECT_TRUE(result->mono_left.empty());
  EXPECT_TRUE(result->depth.empty());
  EXPECT_EQ(result->response.stereo_model().engine(), "fake");
  // Mats travel as raw RGB8.
  const v1::StereoRequest sent = server_.service().stereo_requests().at(0);
  EXPECT_EQ(sent.left().format(), v1::PIXEL_FORMAT_RGB8);
  EXPECT_EQ(sent.left().width(), unsigned(kWidth));
}

TEST_F(DepthClientTest, DecodesEveryEncodingAndOutput) {
  StereoCallOptions options;
  std::vector<v1::Output> outputs = AllStereoOutputs();
  outputs.push_back(v1::OUTPUT_DEPTH);
  SetOutputs(outputs, &options.stereo);
  options.stereo.set_focal_baseline(32.0);
  options.stereo.set_iterations(7);
  for (v1::MapEncoding encoding :
       {v1::MAP_ENCODING_FLOAT32, v1::MAP_ENCODING_FLOAT16, v1::MAP_ENCODING_PNG16}) {
    options.stereo.set_encoding(encoding);
    absl::StatusOr<StereoResult> result = client_->EstimateStereo(Frame("enc"), options);
    ASSERT_TRUE(result.ok()) << result.status();
    // PNG16 holds multiples of 1/256, float16 about 3 significant digits.
    const double tolerance = encoding == v1::MAP_ENCODING_FLOAT32 ? 0 : 0.02;
    const cv::Mat disparity = FakeDepthService::Disparity(kWidth, kHeight);
    EXPECT_LE(MaxDiff(result->disparity, disparity), tolerance);
    EXPECT_LE(MaxDiff(result->mono_left, FakeDepthService::MonoLeft(kWidth, kHeight)), tolerance);
    EXPECT_LE(MaxDiff(result->mono_right, FakeDepthService::MonoRight(kWidth, kHeight)), tolerance);
    EXPECT_LE(MaxDiff(result->scaled_mono_left, 10 * FakeDepthService::MonoLeft(kWidth, kHeight)),
              10 * tolerance);
    EXPECT_FALSE(result->scaled_mono_right.empty());
    EXPECT_LE(MaxDiff(result->depth, 32.0 / disparity), tolerance * 16);
    EXPECT_EQ(result->response.iterations_run(), 7u);
  }
}

TEST_F(DepthClientTest, SendsClientMonoMapsAndOptions) {
  StereoFrame frame = Frame("mono");
  frame.mono_left = cv::Mat(kHeight, kWidth, CV_32FC1, cv::Scalar(0.5));
  frame.mono_right = cv::Mat(kHeight, kWidth, CV_32FC1, cv::Scalar(0.25));
  StereoCallOptions options;
  SetOutputs({v1::OUTPUT_SCALED_MONO_LEFT, v1::OUTPUT_SCALED_MONO_RIGHT}, &options.stereo);
  options.stereo.set_latency_budget_ms(80);
  absl::StatusOr<StereoResult> result = client_->EstimateStereo(frame, options);
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(MaxDiff(result->scaled_mono_left, cv::Mat(kHeight, kWidth, CV_32FC1, cv::Scalar(5))), 0);
  EXPECT_EQ(MaxDiff(result->scaled_mono_right, cv::Mat(kHeight, kWidth, CV_32FC1, cv::Scalar(2.5))), 0);
  EXPECT_TRUE(result->disparity.empty());
  EXPECT_EQ(result->response.tag(), "mono");
  EXPECT_EQ(server_.service().stereo_requests().at(0).options().latency_budget_ms(), 80u);
}

TEST_F(DepthClientTest, RejectsOneMonoMapLocally) {
  StereoFrame frame = Frame("half");
  frame.mono_left = cv::Mat(kHeight, kWidth, CV_32FC1, cv::Scalar(0.5));
  EXPECT_EQ(client_->EstimateStereo(frame).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(server_.service().calls(), 0);
}

TEST_F(DepthClientTest, ServerErrorsKeepCodeAndMessageAndNameTheServer) {
  server_.service().FailNext(1, grpc::StatusCode::INVALID_ARGUMENT, "images differ in size");
  absl::StatusOr<StereoResult> result = client_->EstimateStereo(Frame("bad"));
  EXPECT_EQ(result.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(result.status().message().find("images differ in size"), std::string::npos);
  EXPECT_NE(result.status().message().find(server_.address()), std::string::npos);
}

TEST_F(DepthClientTest, SendsTheBearerToken) {
  ClientOptions options;
  options.bearer_token = "s3cret";
  std::unique_ptr<DepthClient> client = Connect(server_.address(), options);
  ASSERT_TRUE(client->GetServerInfo().ok());
  ASSERT_TRUE(client_->GetServerInfo().ok());
  EXPECT_EQ(server_.service().authorizations(),
            (std::vector<std::string>{"Bearer s3cret", ""}));
}

TEST_F(DepthClientTest, RetriesUnavailable) {
  server_.service().FailNext(2, grpc::StatusCode::UNAVAILABLE, "restarting");
  ASSERT_TRUE(client_->EstimateStereo(Frame("retry")).ok());  // 3 attempts by default.
  EXPECT_EQ(server_.service().calls(), 3);

  ClientOptions once;
  once.retry.max_attempts = 1;
  std::unique_ptr<DepthClient> client = Connect(server_.address(), once);
  server_.service().FailNext(1, grpc::StatusCode::UNAVAILABLE, "restarting");
  EXPECT_EQ(client->EstimateStereo(Frame("no-retry")).status().code(),
            absl::StatusCode::kUnavailable);
}

TEST_F(DepthClientTest, DoesNotRetryOtherCodes) {
  server_.service().FailNext(1, grpc::StatusCode::RESOURCE_EXHAUSTED, "queue full");
  EXPECT_EQ(client_->EstimateStereo(Frame("busy")).status().code(),
            absl::StatusCode::kResourceExhausted);
  EXPECT_EQ(server_.service().calls(), 1);
}

TEST_F(DepthClientTest, EnforcesTheDeadline) {
  ClientOptions options;
  options.deadline_ms = 100;
  std::unique_ptr<DepthClient> client = Connect(server_.address(), options);
  server_.service().SetDelayMs(5000);
  EXPECT_EQ(client->EstimateStereo(Frame("slow")).status().code(),
            absl::StatusCode::kDeadlineExceeded);
}

TEST(DepthClientUnreachableTest, NamesTheAddress) {
  ClientOptions options;
  options.retry.max_attempts = 1;
  options.deadline_ms = 5000;
  std::unique_ptr<DepthClient> client = Connect("127.0.0.1:1", options);
  absl::StatusOr<v1::ServerInfo> info = client->GetServerInfo();
  EXPECT_EQ(info.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_NE(info.status().message().find("127.0.0.1:1"), std::string::npos);
}

TEST_F(DepthClientTest, AsyncCallsAnswerEachTag) {
  std::vector<std::future<absl::StatusOr<StereoResult>>> futures;
  for (int i = 0; i < 8; ++i) futures.push_back(client_->EstimateStereoAsync(Frame(absl::StrCat(i))));
  for (int i = 0; i < 8; ++i) {
    absl::StatusOr<StereoResult> result = futures[i].get();
    ASSERT_TRUE(result.ok()) << result.status();
    EXPECT_EQ(result->response.tag(), absl::StrCat(i));
    EXPECT_EQ(MaxDiff(result->disparity, FakeDepthService::Disparity(kWidth, kHeight)), 0.0);
  }
}

TEST_F(DepthClientTest, AsyncCallbackGetsErrors) {
  server_.service().FailNext(1, grpc::StatusCode::INTERNAL, "engine crashed");
  std::promise<absl::Status> done;
  client_->EstimateStereoAsync(Frame("cb"), {}, [&](absl::StatusOr<StereoResult> result) {
    done.set_value(result.status());
  });
  const absl::Status status = done.get_future().get();
  EXPECT_EQ(status.code(), absl::StatusCode::kInternal);
  EXPECT_NE(status.message().find("engine crashed"), std::string::npos);
}

TEST_F(DepthClientTest, EstimateMono) {
  MonoCallOptions options;
  options.tag = "m";
  options.encoding = v1::MAP_ENCODING_FLOAT16;
  absl::StatusOr<MonoResult> result = client_->EstimateMono(Image(3), options);
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_LE(MaxDiff(result->mono, FakeDepthService::MonoLeft(kWidth, kHeight)), 1e-3);
  EXPECT_EQ(result->response.tag(), "m");
  EXPECT_EQ(result->response.raw_max(), 7.5f);
}

TEST_F(DepthClientTest, GetServerInfo) {
  absl::StatusOr<v1::ServerInfo> info = client_->GetServerInfo();
  ASSERT_TRUE(info.ok()) << info.status();
  EXPECT_EQ(info->version(), "fake-1.0");
  EXPECT_EQ(info->pools_size(), 1);
}

TEST_F(DepthClientTest, HealthFollowsTheServingStatus) {
  using grpc::health::v1::HealthCheckResponse;
  EXPECT_EQ(*client_->Health(), HealthCheckResponse::SERVING);
  server_.SetServing(false);
  EXPECT_EQ(*client_->Health(), HealthCheckResponse::NOT_SERVING);
}

TEST(RoundRobinTest, SpreadsCallsOverEveryAddress) {
  FakeServer a, b;
  std::unique_ptr<DepthClient> client =
      Connect(absl::StrCat("ipv4:", a.address(), ",", b.address()));
  absl::StatusOr<StereoFrame> frame = StereoFrameFromMats(Image(1), Image(2));
  ASSERT_TRUE(frame.ok());
  // round_robin only uses connected backends, so the second may join late.
  for (int i = 0; i < 200 && (a.service().calls() == 0 || b.service().calls() == 0); ++i) {
    ASSERT_TRUE(client->EstimateStereo(*frame).ok());
  }
  EXPECT_GT(a.service().calls(), 0);
  EXPECT_GT(b.service().calls(), 0);
}

TEST(TlsTest, MutualTlsWithTheRightCertificates) {
  FakeServer server(testing::MutualTlsCredentials());
  ClientOptions options;
  options.tls.enabled = true;
  options.tls.root_certs_path = testing::TlsFile("ca.pem");
  options.tls.server_name_override = "depth-server.test";
  options.tls.cert_chain_path = testing::TlsFile("client.pem");
  options.tls.private_key_path = testing::TlsFile("client.key");
  options.bearer_token = "over-tls";
  absl::StatusOr<v1::ServerInfo> info = Connect(server.address(), options)->GetServerInfo();
  ASSERT_TRUE(info.ok()) << info.status();
  EXPECT_EQ(server.service().authorizations(), std::vector<std::string>{"Bearer over-tls"});
}

TEST(TlsTest, RefusesClientsWithoutCertificateOrTls) {
  FakeServer server(testing::MutualTlsCredentials());
  ClientOptions no_cert;
  no_cert.retry.max_attempts = 1;
  no_cert.tls.enabled = true;
  no_cert.tls.root_certs_path = testing::TlsFile("ca.pem");
  no_cert.tls.server_name_override = "depth-server.test";
  EXPECT_EQ(Connect(server.address(), no_cert)->GetServerInfo().status().code(),
            absl::StatusCode::kUnavailable);
  ClientOptions plain;
  plain.retry.max_attempts = 1;
  EXPECT_EQ(Connect(server.address(), plain)->GetServerInfo().status().code(),
            absl::StatusCode::kUnavailable);
  EXPECT_EQ(server.service().calls(), 0);
}

}  // namespace
}  // namespace depth::client
