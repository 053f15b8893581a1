// The neural engines through the running service, against the reference
// fixtures in ../shared (skipped, saying so, when they are absent).
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <grpcpp/grpcpp.h>
#include <torch/torch.h>

#include <cstring>

#include "absl/strings/str_cat.h"
#include "depth/v1/depth_service.grpc.pb.h"
#include "model/checkpoint/checkpoint.h"
#include "server/app/depth_server.h"
#include "server/app/engine_builder.h"
#include "tests/support/fixtures.h"

namespace depth::server {
namespace {

// 1 x 3 x H x W uint8 -> HWC RGB.
cv::Mat ImageFromFixture(const torch::Tensor& chw) {
  torch::Tensor hwc = chw[0].permute({1, 2, 0}).contiguous();
  cv::Mat out(int(hwc.size(0)), int(hwc.size(1)), CV_8UC3);
  std::memcpy(out.data, hwc.data_ptr<uint8_t>(), out.total() * 3);
  return out;
}

void SetRaw(const cv::Mat& rgb, depth::v1::Image* image) {
  image->set_format(depth::v1::PIXEL_FORMAT_RGB8);
  image->set_width(uint32_t(rgb.cols));
  image->set_height(uint32_t(rgb.rows));
  image->set_data(reinterpret_cast<const char*>(rgb.data), rgb.total() * 3);
}

torch::Tensor TensorOf(const depth::v1::Map& map) {
  torch::Tensor t = torch::empty({int64_t(map.height()), int64_t(map.width())});
  EXPECT_EQ(map.data().size(), size_t(t.numel()) * 4);
  std::memcpy(t.data_ptr<float>(), map.data().data(), std::min(map.data().size(), size_t(t.numel()) * 4));
  return t;
}

double MaxAbs(const torch::Tensor& a, const torch::Tensor& b) {
  return (a.reshape(-1) - b.reshape(-1)).abs().max().item<double>();
}

std::unique_ptr<DepthServer> StartServer(DepthServerOptions options) {
  options.host = "127.0.0.1";
  options.port = 0;
  options.metrics_port = 0;
  options.build_engines = BuildEngines;
  // The tests' pairs are small; the default 640x480 would add seconds a server.
  options.pipeline.warm_up.sizes = {cv::Size(128, 64)};
  auto server = DepthServer::Start(std::move(options));
  EXPECT_TRUE(server.ok()) << server.status();
  return server.ok() ? std::move(*server) : nullptr;
}

std::unique_ptr<depth::v1::DepthService::Stub> Connect(const DepthServer& server) {
  return depth::v1::DepthService::NewStub(grpc::CreateChannel(
      absl::StrCat("127.0.0.1:", server.port()), grpc::InsecureChannelCredentials()));
}

TEST(NeuralServiceTest, TorchScriptVfmMonoMatchesTheFixture) {
  DEPTH_REQUIRE_FIXTURE(script, "tiny_vfm.torchscript.pt");
  DEPTH_REQUIRE_FIXTURE(expected_path, "tiny_vfm_expected.safetensors");
  const model::NamedTensors expected = model::ReadSafetensors(expected_path).tensors;
  DepthServerOptions options;
  options.vfm.torchscript_path = script;
  std::unique_ptr<DepthServer> server = StartServer(std::move(options));
  ASSERT_NE(server, nullptr);
  EXPECT_EQ(server->info().vfm_model().engine(), "torchscript");
  auto stub = Connect(*server);

  const cv::Mat left = ImageFromFixture(expected.at("left_u8"));
  const cv::Mat right = ImageFromFixture(expected.at("right_u8"));
  depth::v1::MonoRequest request;
  SetRaw(left, request.mutable_image());
  depth::v1::MonoResponse response;
  grpc::ClientContext context;
  grpc::Status status = stub->EstimateMono(&context, request, &response);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_LE(MaxAbs(TensorOf(response.mono()), expected.at("normalized_per_image")[0]), 1e-4);
  EXPECT_NEAR(response.raw_min(), expected.at("raw")[0].min().item<float>(), 1e-4);
  EXPECT_NEAR(response.raw_max(), expected.at("raw")[0].max().item<float>(), 1e-4);

  // A stereo request asking for mono maps gets the pair normalised jointly.
  depth::v1::StereoRequest stereo;
  SetRaw(left, stereo.mutable_left());
  SetRaw(right, stereo.mutable_right());
  stereo.mutable_options()->add_outputs(depth::v1::OUTPUT_MONO_LEFT);
  stereo.mutable_options()->add_outputs(depth::v1::OUTPUT_MONO_RIGHT);
  depth::v1::StereoResponse stereo_response;
  grpc::ClientContext stereo_context;
  status = stub->EstimateStereo(&stereo_context, stereo, &stereo_response);
  ASSERT_TRUE(status.ok()) << status.error_message();
  const torch::Tensor joint = expected.at("normalized_joint_pair");
  EXPECT_LE(MaxAbs(TensorOf(stereo_response.mono_left()), joint[0]), 1e-4);
  EXPECT_LE(MaxAbs(TensorOf(stereo_response.mono_right()), joint[1]), 1e-4);
}

// EstimateMono is upstream Depth Anything v2 (infer_image) while the stereo
// pipeline keeps Stereo Anywhere's copy; ServerInfo says which is which.
TEST(NeuralServiceTest, EstimateMonoIsUpstreamDepthAnythingV2) {
  DEPTH_REQUIRE_FIXTURE(vfm_weights, "depth_anything_v2_vits_seeded.pth");
  DEPTH_REQUIRE_FIXTURE(expected_path, "mono_upstream_shared.safetensors");
  const model::SafetensorsContents expected = model::ReadSafetensors(expected_path);
  DepthServerOptions options;
  options.vfm.depth_anything_v2_weights = vfm_weights;
  options.vfm.input_size = std::stoi(expected.metadata.at("input_size"));
  std::unique_ptr<DepthServer> server = StartServer(std::move(options));
  ASSERT_NE(server, nullptr);
  EXPECT_EQ(server->info().stereo_vfm_convention(), "stereo_anywhere");
  EXPECT_EQ(server->info().mono_convention(), "upstream");
  auto stub = Connect(*server);

  const torch::Tensor bgr = expected.tensors.at("image_bgr_u8").contiguous();
  const cv::Mat bgr_mat(int(bgr.size(0)), int(bgr.size(1)), CV_8UC3, bgr.data_ptr<uint8_t>());
  cv::Mat rgb;
  cv::cvtColor(bgr_mat, rgb, cv::COLOR_BGR2RGB);
  depth::v1::MonoRequest request;
  SetRaw(rgb, request.mutable_image());
  depth::v1::MonoResponse response;
  grpc::ClientContext context;
  grpc::Status status = stub->EstimateMono(&context, request, &response);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_LE(MaxAbs(TensorOf(response.mono()), expected.tensors.at("mono")), 1e-4);
  const torch::Tensor raw = expected.tensors.at("raw_depth");
  EXPECT_NEAR(response.raw_min(), raw.min().item<float>(), 1e-4);
  EXPECT_NEAR(response.raw_max(), raw.max().item<float>(), 1e-4);
}

// The status a server start fails with (OK if it unexpectedly starts).
absl::Status StartFailure(DepthServerOptions options) {
  options.host = "127.0.0.1";
  options.port = 0;
  options.metrics_port = 0;
  options.build_engines = BuildEngines;
  return DepthServer::Start(std::move(options)).status();
}

TEST(NeuralServiceTest, Fp16VfmPrecisionOffCudaIsRefused) {
  DEPTH_REQUIRE_FIXTURE(vfm_weights, "depth_anything_v2_vits_seeded.pth");
  DepthServerOptions options;
  options.vfm.depth_anything_v2_weights = vfm_weights;
  options.compute.precision = model::Precision::kFloat16;
  const absl::Status status = StartFailure(std::move(options));
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("--precision"), std::string::npos);
}

TEST(NeuralServiceTest, MissingVfmFileIsAClearStartError) {
  DepthServerOptions options;
  options.vfm.torchscript_path = "/nonexistent/model.pt";
  const absl::Status status = StartFailure(std::move(options));
  EXPECT_EQ(status.code(), absl::StatusCode::kNotFound);
  EXPECT_NE(status.message().find("/nonexistent/model.pt"), std::string::npos);
}


// Client mono maps of the fixture, as a request would carry them.
void SetFixtureMono(const model::NamedTensors& fixture, depth::v1::StereoRequest* request) {
  for (auto [name, map] : {std::pair{"mono_left", request->mutable_mono_left()},
                           std::pair{"mono_right", request->mutable_mono_right()}}) {
    const torch::Tensor& full = fixture.at(name);
    const int64_t h = full.size(-2), w = full.size(-1);
    const torch::Tensor m = full.reshape({h, w}).contiguous();
    map->set_width(uint32_t(w));
    map->set_height(uint32_t(h));
    map->set_data(m.data_ptr<float>(), size_t(m.numel()) * 4);
  }
}

TEST(NeuralServiceTest, WarmStartedStreamsRespectTheirIterationsAndReset) {
  DEPTH_REQUIRE_FIXTURE(stereo_weights, "stereoanywhere_seeded.pth");
  DEPTH_REQUIRE_FIXTURE(pipeline_path, "pipeline_shared.safetensors");
  const model::NamedTensors fixture = model::ReadSafetensors(pipeline_path).tensors;
  DepthServerOptions options;
  options.stereo_weights = stereo_weights;
  options.service.limits.default_iterations = 4;
  std::unique_ptr<DepthServer> server = StartServer(std::move(options));
  ASSERT_NE(server, nullptr);
  auto stub = Connect(*server);

  const cv::Mat left = ImageFromFixture(fixture.at("left_u8"));
  const cv::Mat right = ImageFromFixture(fixture.at("right_u8"));
  cv::Mat other_left = 255 - left, other_right = 255 - right;  // an abrupt scene change
  grpc::ClientContext context;
  auto stream = stub->StreamStereo(&context);
  auto frame = [&](const cv::Mat& l, const cv::Mat& r, bool reset) {
    depth::v1::StereoRequest request;
    SetRaw(l, request.mutable_left());
    SetRaw(r, request.mutable_right());
    SetFixtureMono(fixture, &request);
    request.set_reset_temporal_state(reset);
    return request;
  };
  depth::v1::StereoRequest first = frame(left, right, false);
  first.mutable_options()->set_warm_start(true);
  first.mutable_options()->set_warm_start_iterations(2);
  ASSERT_TRUE(stream->Write(first));
  ASSERT_TRUE(stream->Write(frame(left, right, false)));
  ASSERT_TRUE(stream->Write(frame(left, right, false)));
  ASSERT_TRUE(stream->Write(frame(left, right, true)));
  ASSERT_TRUE(stream->Write(frame(other_left, other_right, false)));
  stream->WritesDone();
  std::vector<depth::v1::StereoResponse> responses;
  depth::v1::StereoResponse r;
  while (stream->Read(&r)) responses.push_back(r);
  ASSERT_TRUE(stream->Finish().ok());
  ASSERT_EQ(responses.size(), 6u);
  const bool expected_warm[] = {false, true, true, false, false};
  const uint32_t expected_iterations[] = {4, 2, 2, 4, 4};
  for (int i = 0; i < 5; ++i) {
    EXPECT_EQ(responses[i].warm_started(), expected_warm[i]) << i;
    EXPECT_EQ(responses[i].iterations_run(), expected_iterations[i]) << i;
  }
}

TEST(NeuralServiceTest, ABudgetBelowTheMinimumIsRefusedAtOnce) {
  DEPTH_REQUIRE_FIXTURE(stereo_weights, "stereoanywhere_seeded.pth");
  DEPTH_REQUIRE_FIXTURE(pipeline_path, "pipeline_shared.safetensors");
  const model::NamedTensors fixture = model::ReadSafetensors(pipeline_path).tensors;
  DepthServerOptions options;
  options.stereo_weights = stereo_weights;
  options.service.limits.default_iterations = 4;
  options.service.limits.min_iterations = 4;
  std::unique_ptr<DepthServer> server = StartServer(std::move(options));
  ASSERT_NE(server, nullptr);
  auto stub = Connect(*server);
  depth::v1::StereoRequest request;
  SetRaw(ImageFromFixture(fixture.at("left_u8")), request.mutable_left());
  SetRaw(ImageFromFixture(fixture.at("right_u8")), request.mutable_right());
  SetFixtureMono(fixture, &request);
  // Teaches the server this size's costs: the first run at a size is
  // discarded (it pays for one-time set-up), the second kept.
  for (int i = 0; i < 2; ++i) {
    depth::v1::StereoResponse response;
    grpc::ClientContext context;
    ASSERT_TRUE(stub->EstimateStereo(&context, request, &response).ok());
    EXPECT_EQ(response.iterations_run(), 4u);
    EXPECT_FALSE(response.budget_cut());
  }
  request.mutable_options()->set_latency_budget_ms(1);
  depth::v1::StereoResponse response;
  grpc::ClientContext context;
  grpc::Status status = stub->EstimateStereo(&context, request, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
  // The admission check's message: refused from the estimate, before compute.
  EXPECT_NE(status.error_message().find("latency budget"), std::string::npos) << status.error_message();
}

// Section 7: a gray pair takes the reference's 1-channel path, sent as GRAY8
// pixels or as 1-channel PNG files.
TEST(NeuralServiceTest, GrayPairsMatchTheReferenceAsGray8AndAsGrayPng) {
  DEPTH_REQUIRE_FIXTURE(stereo_weights, "stereoanywhere_seeded.pth");
  DEPTH_REQUIRE_FIXTURE(gray_path, "gray_shared.safetensors");
  const model::SafetensorsContents fixture = model::ReadSafetensors(gray_path);
  const model::NamedTensors& expected = fixture.tensors;
  DepthServerOptions options;
  options.stereo_weights = stereo_weights;
  std::unique_ptr<DepthServer> server = StartServer(std::move(options));
  ASSERT_NE(server, nullptr);
  auto stub = Connect(*server);
  auto gray = [&](const char* name) {
    const torch::Tensor t = expected.at(name).contiguous();
    return cv::Mat(int(t.size(0)), int(t.size(1)), CV_8UC1, t.data_ptr<uint8_t>()).clone();
  };
  const cv::Mat left = gray("left_gray_u8"), right = gray("right_gray_u8");
  for (const bool png : {false, true}) {
    depth::v1::StereoRequest request;
    for (auto [mat, image] : {std::pair{&left, request.mutable_left()},
                              std::pair{&right, request.mutable_right()}}) {
      if (png) {
        std::vector<unsigned char> bytes;
        ASSERT_TRUE(cv::imencode(".png", *mat, bytes));
        image->set_format(depth::v1::PIXEL_FORMAT_ENCODED);
        image->set_data(bytes.data(), bytes.size());
      } else {
        image->set_format(depth::v1::PIXEL_FORMAT_GRAY8);
        image->set_width(uint32_t(mat->cols));
        image->set_height(uint32_t(mat->rows));
        image->set_data(reinterpret_cast<const char*>(mat->data), mat->total());
      }
    }
    SetFixtureMono(expected, &request);
    auto* opts = request.mutable_options();
    opts->set_iterations(uint32_t(std::stoi(fixture.metadata.at("iters"))));
    for (auto o : {depth::v1::OUTPUT_DISPARITY, depth::v1::OUTPUT_CONFIDENCE,
                   depth::v1::OUTPUT_SCALED_MONO_LEFT, depth::v1::OUTPUT_SCALED_MONO_RIGHT}) {
      opts->add_outputs(o);
    }
    depth::v1::StereoResponse response;
    grpc::ClientContext context;
    grpc::Status status = stub->EstimateStereo(&context, request, &response);
    ASSERT_TRUE(status.ok()) << status.error_message();
    SCOPED_TRACE(png ? "gray PNG files" : "GRAY8 pixels");
    EXPECT_LE(MaxAbs(TensorOf(response.disparity()), expected.at("disparity")), 2e-3);
    EXPECT_LE(MaxAbs(TensorOf(response.scaled_mono_left()), expected.at("scaled_mono_left")), 2e-3);
    EXPECT_LE(MaxAbs(TensorOf(response.scaled_mono_right()), expected.at("scaled_mono_right")),
              2e-3);
    EXPECT_LE(MaxAbs(TensorOf(response.confidence()), expected.at("confidence")), 5e-5);
  }
}

// Section 8: the right view's disparity and the stereo confidence.
TEST(NeuralServiceTest, RightViewAndStereoConfidenceMatchTheReference) {
  DEPTH_REQUIRE_FIXTURE(stereo_weights, "stereoanywhere_seeded.pth");
  DEPTH_REQUIRE_FIXTURE(pipeline_path, "pipeline_shared.safetensors");
  DEPTH_REQUIRE_FIXTURE(lr_path, "lr_shared.safetensors");
  const model::SafetensorsContents fixture = model::ReadSafetensors(pipeline_path);
  const model::NamedTensors lr = model::ReadSafetensors(lr_path).tensors;
  DepthServerOptions options;
  options.stereo_weights = stereo_weights;
  std::unique_ptr<DepthServer> server = StartServer(std::move(options));
  ASSERT_NE(server, nullptr);
  auto stub = Connect(*server);
  depth::v1::StereoRequest request;
  SetRaw(ImageFromFixture(fixture.tensors.at("left_u8")), request.mutable_left());
  SetRaw(ImageFromFixture(fixture.tensors.at("right_u8")), request.mutable_right());
  SetFixtureMono(fixture.tensors, &request);
  auto* opts = request.mutable_options();
  opts->set_iterations(uint32_t(std::stoi(fixture.metadata.at("iters"))));
  opts->add_outputs(depth::v1::OUTPUT_DISPARITY);
  opts->add_outputs(depth::v1::OUTPUT_DISPARITY_RIGHT);
  opts->add_outputs(depth::v1::OUTPUT_STEREO_CONFIDENCE);
  depth::v1::StereoResponse response;
  grpc::ClientContext context;
  grpc::Status status = stub->EstimateStereo(&context, request, &response);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_LE(MaxAbs(TensorOf(response.disparity()), fixture.tensors.at("disparity")), 2e-3);
  EXPECT_LE(MaxAbs(TensorOf(response.disparity_right()), lr.at("disparity_right")), 2e-3);
  EXPECT_LE(MaxAbs(TensorOf(response.stereo_confidence()), lr.at("stereo_confidence")), 1e-3);
}

// Full neural pipeline: images in, VFM pool -> stereo pool, every map out;
// or, with client mono maps, the stereo pool alone.
class NeuralPipelineTest : public ::testing::TestWithParam<bool> {};

TEST_P(NeuralPipelineTest, MatchesTheReferencePipeline) {
  const bool client_mono = GetParam();
  DEPTH_REQUIRE_FIXTURE(stereo_weights, "stereoanywhere_seeded.pth");
  DEPTH_REQUIRE_FIXTURE(vfm_weights, "depth_anything_v2_vits_seeded.pth");
  DEPTH_REQUIRE_FIXTURE(pipeline_path, "pipeline_shared.safetensors");
  const model::SafetensorsContents fixture = model::ReadSafetensors(pipeline_path);
  const model::NamedTensors& expected = fixture.tensors;
  DepthServerOptions options;
  options.stereo_weights = stereo_weights;
  if (!client_mono) {
    options.vfm.depth_anything_v2_weights = vfm_weights;
    options.vfm.input_size = std::stoi(fixture.metadata.at("mono_input_size"));
  }
  std::unique_ptr<DepthServer> server = StartServer(std::move(options));
  ASSERT_NE(server, nullptr);
  EXPECT_EQ(server->info().stereo_model().engine(), "stereoanywhere");
  auto stub = Connect(*server);

  depth::v1::StereoRequest request;
  SetRaw(ImageFromFixture(expected.at("left_u8")), request.mutable_left());
  SetRaw(ImageFromFixture(expected.at("right_u8")), request.mutable_right());
  if (client_mono) SetFixtureMono(expected, &request);
  auto* opts = request.mutable_options();
  opts->set_iterations(uint32_t(std::stoi(fixture.metadata.at("iters"))));
  for (auto o : {depth::v1::OUTPUT_DISPARITY, depth::v1::OUTPUT_CONFIDENCE,
                 depth::v1::OUTPUT_SCALED_MONO_LEFT, depth::v1::OUTPUT_SCALED_MONO_RIGHT,
                 depth::v1::OUTPUT_MONO_LEFT, depth::v1::OUTPUT_MONO_RIGHT}) {
    opts->add_outputs(o);
  }
  depth::v1::StereoResponse response;
  grpc::ClientContext context;
  grpc::Status status = stub->EstimateStereo(&context, request, &response);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(response.iterations_run(), 8u);
  EXPECT_LE(MaxAbs(TensorOf(response.mono_left()), expected.at("mono_left")), 1e-4);
  EXPECT_LE(MaxAbs(TensorOf(response.mono_right()), expected.at("mono_right")), 1e-4);
  EXPECT_LE(MaxAbs(TensorOf(response.disparity()), expected.at("disparity")), 2e-3);
  EXPECT_LE(MaxAbs(TensorOf(response.scaled_mono_left()), expected.at("scaled_mono_left")), 2e-3);
  EXPECT_LE(MaxAbs(TensorOf(response.scaled_mono_right()), expected.at("scaled_mono_right")), 2e-3);
  EXPECT_LE(MaxAbs(TensorOf(response.confidence()), expected.at("confidence")), 5e-5);
}

INSTANTIATE_TEST_SUITE_P(MonoSource, NeuralPipelineTest, ::testing::Values(false, true),
                         [](const auto& info) { return info.param ? "ClientMono" : "ServerVfm"; });

}  // namespace
}  // namespace depth::server
