// An in-process DepthServer on loopback for the hardening tests (SGBM or the
// fake engines of tests/server/fake_engines.h), with request builders and a
// health probe.
#ifndef DEPTH_TESTS_HARDENING_HARDENING_SERVER_H_
#define DEPTH_TESTS_HARDENING_HARDENING_SERVER_H_

#include <gtest/gtest.h>

#include <grpcpp/grpcpp.h>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "depth/v1/depth_service.grpc.pb.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "server/app/depth_server.h"
#include "tests/server/test_engines.h"

namespace depth::testing {

inline cv::Mat RandomRgb(int w, int h, int seed) {
  cv::Mat m(h, w, CV_8UC3);
  cv::RNG rng(seed);
  rng.fill(m, cv::RNG::UNIFORM, 0, 255);
  return m;
}

inline void SetRaw(const cv::Mat& rgb, depth::v1::Image* image) {
  image->set_format(depth::v1::PIXEL_FORMAT_RGB8);
  image->set_width(uint32_t(rgb.cols));
  image->set_height(uint32_t(rgb.rows));
  image->set_stride(0);
  image->set_data(reinterpret_cast<const char*>(rgb.data), rgb.total() * rgb.elemSize());
}

// `mat` as a PNG file (any depth and channel count imencode accepts).
inline std::string EncodePng(const cv::Mat& mat) {
  std::vector<uchar> bytes;
  EXPECT_TRUE(cv::imencode(".png", mat, bytes));
  return std::string(bytes.begin(), bytes.end());
}

inline std::string EncodeJpeg(const cv::Mat& mat) {
  std::vector<uchar> bytes;
  EXPECT_TRUE(cv::imencode(".jpg", mat, bytes));
  return std::string(bytes.begin(), bytes.end());
}

inline void SetEncoded(const std::string& bytes, depth::v1::Image* image) {
  image->Clear();
  image->set_format(depth::v1::PIXEL_FORMAT_ENCODED);
  image->set_data(bytes);
}

inline depth::v1::StereoRequest RawPair(int w, int h, int seed, const std::string& tag = "") {
  depth::v1::StereoRequest r;
  r.set_tag(tag);
  SetRaw(RandomRgb(w, h, seed), r.mutable_left());
  SetRaw(RandomRgb(w, h, seed + 1), r.mutable_right());
  return r;
}

class InProcessServer {
 public:
  // Starts `options` on 127.0.0.1 with an ephemeral port and no metrics port.
  explicit InProcessServer(server::DepthServerOptions options) {
    options.host = "127.0.0.1";
    options.port = 0;
    options.metrics_port = 0;
    auto server = server::DepthServer::Start(std::move(options));
    EXPECT_TRUE(server.ok()) << server.status();
    if (!server.ok()) return;
    server_ = std::move(*server);
    grpc::ChannelArguments args;
    args.SetMaxSendMessageSize(-1);
    args.SetMaxReceiveMessageSize(-1);
    channel_ = grpc::CreateCustomChannel(absl::StrCat("127.0.0.1:", server_->port()),
                                         grpc::InsecureChannelCredentials(), args);
    stub_ = depth::v1::DepthService::NewStub(channel_);
  }

  bool ok() const { return server_ != nullptr; }
  server::DepthServer& server() { return *server_; }
  depth::v1::DepthService::Stub* stub() { return stub_.get(); }

  grpc::Status Stereo(const depth::v1::StereoRequest& request, depth::v1::StereoResponse* response,
                      absl::Duration timeout = absl::Seconds(60)) {
    grpc::ClientContext context;
    context.set_deadline(absl::ToChronoTime(absl::Now() + timeout));
    return stub_->EstimateStereo(&context, request, response);
  }

  // True while the whole server reports SERVING.
  bool Serving() {
    auto health = grpc::health::v1::Health::NewStub(channel_);
    grpc::ClientContext context;
    context.set_deadline(absl::ToChronoTime(absl::Now() + absl::Seconds(10)));
    grpc::health::v1::HealthCheckResponse response;
    return health->Check(&context, {}, &response).ok() &&
           response.status() == grpc::health::v1::HealthCheckResponse::SERVING;
  }

  // A gauge or counter value from the metrics registry (-1 when absent).
  double Metric(const std::string& series) {
    const std::string text = server_->metrics().Serialize();
    const std::string prefix = series + " ";
    const size_t at = text.find("\n" + prefix);
    if (at == std::string::npos) return -1;
    return std::stod(text.substr(at + 1 + prefix.size()));
  }

 private:
  std::unique_ptr<server::DepthServer> server_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<depth::v1::DepthService::Stub> stub_;
};

// SGBM with unbatched pools, as a small production server.
inline server::DepthServerOptions SgbmServerOptions() {
  server::DepthServerOptions options;
  options.build_engines = server::testing::BuildWith([](const server::EngineContext& context) {
    server::PipelineEngines engines;
    engines.stereo = server::testing::Sgbm(context);
    return engines;
  });
  return options;
}

}  // namespace depth::testing

#endif  // DEPTH_TESTS_HARDENING_HARDENING_SERVER_H_
