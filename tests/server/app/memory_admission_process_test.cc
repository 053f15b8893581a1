// Memory admission end to end: a depth_server process with a small budget
// (--max_memory_mb=3000) and the seeded Stereo Anywhere weights given 1080 x
// 1920 pairs (an estimated ~35 GB at full scale). Its peak resident size
// (VmHWM of /proc/<pid>/status, reset once the server is idle) must stay
// within the budget above its idle size throughout.
#include <gtest/gtest.h>

#include <grpcpp/grpcpp.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/core.hpp>

#include "depth/v1/depth_service.grpc.pb.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "tests/support/depth_server_ports.h"
#include "tests/support/fixtures.h"
#include "tests/support/http_exchange.h"
#include "tests/support/metrics_text.h"
#include "tests/support/subprocess.h"

namespace depth::server {
namespace {

using testing::Subprocess;

constexpr int64_t kBudgetMiB = 3000;
constexpr int kWidth = 1920, kHeight = 1080;

// A "VmRSS" / "VmHWM" line of /proc/<pid>/status, MiB.
double StatusMiB(pid_t pid, const std::string& key) {
  std::ifstream status("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(status, line)) {
    if (line.rfind(key + ":", 0) == 0) return std::stod(line.substr(key.size() + 1)) / 1024.0;
  }
  return -1;
}

depth::v1::StereoRequest LargePair() {
  cv::Mat left(kHeight, kWidth, CV_8UC3), right(kHeight, kWidth, CV_8UC3);
  cv::randu(left, 0, 255);
  cv::randu(right, 0, 255);
  cv::Mat mono(kHeight, kWidth, CV_32F);
  for (int x = 0; x < kWidth; ++x) mono.col(x).setTo(float(x) / (kWidth - 1));
  depth::v1::StereoRequest request;
  for (auto [image, mat] : {std::pair{request.mutable_left(), &left},
                            std::pair{request.mutable_right(), &right}}) {
    image->set_format(depth::v1::PIXEL_FORMAT_RGB8);
    image->set_width(kWidth);
    image->set_height(kHeight);
    image->set_data(mat->data, mat->total() * mat->elemSize());
  }
  for (depth::v1::MonoMap* map : {request.mutable_mono_left(), request.mutable_mono_right()}) {
    map->set_width(kWidth);
    map->set_height(kHeight);
    map->set_data(mono.data, mono.total() * mono.elemSize());
  }
  request.mutable_options()->set_iterations(1);
  return request;
}

class MemoryAdmissionProcessTest : public ::testing::Test {
 protected:
  void StartServer(const std::string& weights) {
    server_ = std::make_unique<Subprocess>(std::vector<std::string>{
        testing::BuiltBinary("depth_server"), "--host=127.0.0.1", "--port=0", "--metrics_port=-1",
        "--stereo_weights=" + weights, "--max_memory_mb=" + std::to_string(kBudgetMiB),
        "--stereo_workers=2", "--stereo_threads=1", "--iters=1", "--warmup_sizes=128x64"});
    ASSERT_TRUE(server_->started());
    const std::optional<testing::ServerPorts> ports =
        testing::WaitForServerPorts(*server_, std::chrono::seconds(120));
    ASSERT_TRUE(ports.has_value()) << server_->output();
    metrics_port_ = ports->metrics;
    grpc::ChannelArguments args;
    args.SetMaxReceiveMessageSize(128 << 20);
    args.SetMaxSendMessageSize(128 << 20);
    channel_ = grpc::CreateCustomChannel("127.0.0.1:" + std::to_string(ports->grpc),
                                         grpc::InsecureChannelCredentials(), args);
    stub_ = depth::v1::DepthService::NewStub(channel_);
    // From here on the high-water mark counts only what requests add.
    std::ofstream("/proc/" + std::to_string(server_->pid()) + "/clear_refs") << "5";
    idle_mib_ = StatusMiB(server_->pid(), "VmRSS");
  }

  void ExpectPeakWithinBudget() {
    const double peak = StatusMiB(server_->pid(), "VmHWM");
    EXPECT_LE(peak, idle_mib_ + kBudgetMiB) << "idle " << idle_mib_ << " MiB";
    std::printf("idle_rss_mib=%.0f peak_rss_mib=%.0f budget_mib=%lld\n", idle_mib_, peak,
                static_cast<long long>(kBudgetMiB));
  }

  // The value of a /metrics series (its name and labels as printed).
  double Metric(const std::string& series) {
    const std::string text = testing::HttpGet(metrics_port_, "/metrics");
    const std::optional<double> value = testing::MetricValue(text, series);
    EXPECT_TRUE(value.has_value()) << series << " not in\n" << text;
    return value.value_or(-1);
  }

  std::unique_ptr<Subprocess> server_;
  int metrics_port_ = 0;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<depth::v1::DepthService::Stub> stub_;
  double idle_mib_ = 0;
};

TEST_F(MemoryAdmissionProcessTest, RefusesAtOnceOrDownscalesAndStaysWithinTheBudget) {
  DEPTH_REQUIRE_FIXTURE(weights, "stereoanywhere_seeded.pth");
  StartServer(weights);
  ASSERT_TRUE(stub_);

  depth::v1::ServerInfo info;
  {
    grpc::ClientContext context;
    ASSERT_TRUE(stub_->GetServerInfo(&context, {}, &info).ok());
  }
  EXPECT_EQ(info.memory_budget_bytes(), uint64_t(kBudgetMiB) << 20);
  EXPECT_GT(info.max_full_scale_width(), 0u);
  EXPECT_LT(info.max_full_scale_width(), uint32_t(kWidth));
  EXPECT_EQ(info.max_full_scale_pixels(),
            uint64_t(info.max_full_scale_width()) * info.max_full_scale_height());

  const depth::v1::StereoRequest request = LargePair();
  {
    grpc::ClientContext context;
    depth::v1::StereoResponse response;
    const auto start = std::chrono::steady_clock::now();
    const grpc::Status status = stub_->EstimateStereo(&context, request, &response);
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    EXPECT_EQ(status.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << status.error_message();
    EXPECT_LT(seconds, 0.9);
    const std::string& message = status.error_message();
    EXPECT_NE(message.find("1920x1080 needs an estimated"), std::string::npos) << message;
    EXPECT_NE(message.find("memory budget of 2.93 GiB"), std::string::npos) << message;
    EXPECT_NE(message.find("the largest pair of this aspect that fits at full scale is"),
              std::string::npos)
        << message;
  }
  {
    grpc::health::v1::HealthCheckRequest health_request;
    grpc::health::v1::HealthCheckResponse health_response;
    grpc::ClientContext context;
    ASSERT_TRUE(grpc::health::v1::Health::NewStub(channel_)
                    ->Check(&context, health_request, &health_response)
                    .ok());
    EXPECT_EQ(health_response.status(), grpc::health::v1::HealthCheckResponse::SERVING);
  }

  // Three at once with allow_downscale: each runs at the scale it reports, at
  // full output size, one after the other within the budget.
  depth::v1::StereoRequest downscaled = request;
  downscaled.mutable_options()->set_allow_downscale(true);
  std::vector<grpc::Status> statuses(3);
  std::vector<depth::v1::StereoResponse> responses(3);
  std::vector<std::thread> callers;
  for (int i = 0; i < 3; ++i) {
    callers.emplace_back([&, i] {
      grpc::ClientContext context;
      context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(300));
      statuses[i] = stub_->EstimateStereo(&context, downscaled, &responses[i]);
    });
  }
  for (std::thread& t : callers) t.join();
  for (int i = 0; i < 3; ++i) {
    ASSERT_TRUE(statuses[i].ok()) << statuses[i].error_message();
    EXPECT_GT(responses[i].inference_scale(), 1.5f);
    EXPECT_EQ(responses[i].inference_scale(), responses[0].inference_scale());
    EXPECT_EQ(responses[i].disparity().width(), uint32_t(kWidth));
    EXPECT_EQ(responses[i].disparity().height(), uint32_t(kHeight));
  }
  std::printf("inference_scale=%.2f max_full_scale=%ux%u\n", responses[0].inference_scale(),
              info.max_full_scale_width(), info.max_full_scale_height());
  ExpectPeakWithinBudget();

  // /metrics shows the budget and what the batches reserved: at most the
  // budget at once, nothing once they are done.
  const double budget = double(kBudgetMiB << 20);
  EXPECT_EQ(Metric("depth_memory_bytes{state=\"budget\"}"), budget);
  const double peak = Metric("depth_memory_bytes{state=\"peak\"}");
  EXPECT_GT(peak, 0.5 * budget);
  EXPECT_LE(peak, budget);
  EXPECT_EQ(Metric("depth_memory_bytes{state=\"reserved\"}"), 0);
  EXPECT_EQ(Metric("depth_memory_waiting_batches"), 0);
  std::printf("reserved_peak_mib=%.0f\n", peak / (1 << 20));
}

}  // namespace
}  // namespace depth::server
