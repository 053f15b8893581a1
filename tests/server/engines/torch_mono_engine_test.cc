// The server's Depth Anything v2 engines: the stereo pipeline's convention and
// upstream's (EstimateMono) from one loaded network.
#include "server/engines/torch_mono_engine.h"

#include <cstring>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <torch/torch.h>

#include "model/checkpoint/checkpoint.h"
#include "tests/support/fixtures.h"

namespace depth::server {
namespace {

cv::Mat MatOf(const torch::Tensor& hwc_u8) {
  const torch::Tensor bytes = hwc_u8.contiguous();
  const int channels = bytes.dim() == 3 ? int(bytes.size(2)) : 1;
  cv::Mat out(int(bytes.size(0)), int(bytes.size(1)), CV_8UC(channels));
  std::memcpy(out.data, bytes.data_ptr<uint8_t>(), out.total() * channels);
  return out;
}

cv::Mat MapOf(const torch::Tensor& hw) {
  const torch::Tensor m = hw.reshape({hw.size(-2), hw.size(-1)}).contiguous();
  cv::Mat out(int(m.size(0)), int(m.size(1)), CV_32F);
  std::memcpy(out.data, m.data_ptr<float>(), out.total() * sizeof(float));
  return out;
}

// (m - min) / (max - min) over the maps together.
std::vector<cv::Mat> NormalizedTogether(const std::vector<cv::Mat>& maps) {
  double low = 1e30, high = -1e30;
  for (const cv::Mat& m : maps) {
    double a, b;
    cv::minMaxLoc(m, &a, &b);
    low = std::min(low, a);
    high = std::max(high, b);
  }
  std::vector<cv::Mat> out;
  for (const cv::Mat& m : maps) out.push_back((m - low) / (high - low));
  return out;
}

class TorchMonoEnginesTest : public ::testing::Test {
 protected:
  void SetUp() override {
    weights_ = testing::StereoAnywhereFixture("depth_anything_v2_vits_seeded.pth");
    if (weights_.empty()) GTEST_SKIP() << "../shared/fixtures/stereoanywhere is absent: skipped";
    TorchMonoOptions options;
    options.depth_anything_v2_weights = weights_;
    options.input_size = 266;
    auto engines = CreateTorchMonoEngines(options);
    ASSERT_TRUE(engines.ok()) << engines.status();
    engines_ = std::move(*engines);
  }

  static std::vector<cv::Mat> Run(MonoEngineFactory& factory,
                                  const std::vector<const cv::Mat*>& images) {
    auto engine = factory.CreateInstance();
    EXPECT_TRUE(engine.ok());
    auto out = (*engine)->Run(images);
    EXPECT_TRUE(out.ok()) << out.status();
    return out.ok() ? *out : std::vector<cv::Mat>{};
  }

  std::string weights_;
  TorchMonoEngines engines_;
};

TEST_F(TorchMonoEnginesTest, IdentitiesNameTheirConventions) {
  EXPECT_EQ(engines_.stereo_vfm->Identity().convention, "stereo_anywhere");
  EXPECT_EQ(engines_.estimate_mono->Identity().convention, "upstream");
  EXPECT_EQ(engines_.estimate_mono->Identity().encoder, "vits");
}

TEST_F(TorchMonoEnginesTest, EstimateMonoIsUpstreamInferImage) {
  const std::string path = testing::StereoAnywhereFixture("mono_upstream_shared.safetensors");
  if (path.empty()) GTEST_SKIP() << "mono_upstream_shared.safetensors is absent";
  const model::NamedTensors fixture = model::ReadSafetensors(path).tensors;
  cv::Mat rgb;
  cv::cvtColor(MatOf(fixture.at("image_bgr_u8")), rgb, cv::COLOR_BGR2RGB);
  const std::vector<cv::Mat> raw = Run(*engines_.estimate_mono, {&rgb});
  ASSERT_EQ(raw.size(), 1u);
  EXPECT_LE(cv::norm(raw[0], MapOf(fixture.at("raw_depth")), cv::NORM_INF), 1e-4);
  EXPECT_LE(cv::norm(NormalizedTogether(raw)[0], MapOf(fixture.at("mono")), cv::NORM_INF), 1e-4);
}

TEST_F(TorchMonoEnginesTest, TheStereoVfmKeepsStereoAnywheresCopy) {
  const std::string path = testing::StereoAnywhereFixture("pipeline_shared.safetensors");
  if (path.empty()) GTEST_SKIP() << "pipeline_shared.safetensors is absent";
  const model::NamedTensors fixture = model::ReadSafetensors(path).tensors;
  const cv::Mat left = MatOf(fixture.at("left_u8")[0].permute({1, 2, 0}));
  const cv::Mat right = MatOf(fixture.at("right_u8")[0].permute({1, 2, 0}));
  const std::vector<cv::Mat> mono = NormalizedTogether(Run(*engines_.stereo_vfm, {&left, &right}));
  ASSERT_EQ(mono.size(), 2u);
  EXPECT_LE(cv::norm(mono[0], MapOf(fixture.at("mono_left")), cv::NORM_INF), 1e-4);
  EXPECT_LE(cv::norm(mono[1], MapOf(fixture.at("mono_right")), cv::NORM_INF), 1e-4);
}

}  // namespace
}  // namespace depth::server
