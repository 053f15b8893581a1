#include "model/depth_anything_v2/depth_anything_v2.h"

#include <set>
#include <stdexcept>
#include <string>

#include <ATen/Parallel.h>
#include <gtest/gtest.h>
#include <torch/torch.h>

#include "model/checkpoint/checkpoint.h"
#include "tests/support/fixtures.h"

namespace depth::model {
namespace {

NamedTensors WithClsToken(int64_t width) {
  return {{"pretrained.cls_token", torch::zeros({1, 1, width})}};
}

TEST(DepthAnythingV2ConfigTest, OfficialConfigurations) {
  const auto vits = DepthAnythingV2ConfigFor("vits");
  EXPECT_EQ(vits.backbone.embed_dim, 384);
  EXPECT_EQ(vits.head.features, 64);
  EXPECT_EQ(vits.intermediate_layers, (std::vector<int64_t>{2, 5, 8, 11}));
  const auto vitb = DepthAnythingV2ConfigFor("vitb");
  EXPECT_EQ(vitb.backbone.num_heads, 12);
  EXPECT_EQ(vitb.head.out_channels, (std::array<int64_t, 4>{96, 192, 384, 768}));
  const auto vitl = DepthAnythingV2ConfigFor("vitl");
  EXPECT_EQ(vitl.backbone.depth, 24);
  EXPECT_EQ(vitl.intermediate_layers, (std::vector<int64_t>{4, 11, 17, 23}));
  EXPECT_EQ(vitl.head.features, 256);
  EXPECT_THROW(DepthAnythingV2ConfigFor("vitg"), std::invalid_argument);
}

TEST(InferDepthAnythingV2EncoderTest, ToldByEmbeddingWidth) {
  EXPECT_EQ(InferDepthAnythingV2Encoder(WithClsToken(384)), "vits");
  EXPECT_EQ(InferDepthAnythingV2Encoder(WithClsToken(768)), "vitb");
  EXPECT_EQ(InferDepthAnythingV2Encoder(WithClsToken(1024)), "vitl");
  EXPECT_THROW(InferDepthAnythingV2Encoder(WithClsToken(1536)), CheckpointError);
  EXPECT_THROW(InferDepthAnythingV2Encoder({{"cls_token", torch::zeros({1, 1, 384})}}),
               CheckpointError);
}

TEST(DepthAnythingV2Test, OutputIsNonNegativeMapAtInputSize) {
  torch::manual_seed(0);
  DepthAnythingV2 net(DepthAnythingV2ConfigFor("vits"));
  net->eval();
  torch::NoGradGuard no_grad;
  const torch::Tensor depth = net->forward(torch::randn({2, 3, 28, 42}));
  EXPECT_EQ(depth.sizes(), (std::vector<int64_t>{2, 28, 42}));
  EXPECT_GE(depth.min().item<float>(), 0);
}

// The seeded official-format vits checkpoint (float16 file, float32 compute)
// on the reference's preprocessed fixture pair.
TEST(DepthAnythingV2Test, MatchesReferenceRawDepth) {
  DEPTH_REQUIRE_FIXTURE(weights, "depth_anything_v2_vits_seeded.pth");
  DEPTH_REQUIRE_FIXTURE(pipeline, "pipeline_shared.safetensors");
  at::set_num_threads(2);
  const NamedTensors state_dict = ReadCheckpoint(weights);
  ASSERT_EQ(InferDepthAnythingV2Encoder(state_dict), "vits");
  DepthAnythingV2 net(DepthAnythingV2ConfigFor("vits"));
  LoadStateDict(*net, state_dict);
  net->eval();

  const NamedTensors fixture = ReadSafetensors(pipeline).tensors;
  c10::InferenceMode inference;
  const torch::Tensor depth = net->forward(fixture.at("vfm_input"));
  const torch::Tensor& expected = fixture.at("vfm_raw_depth");
  ASSERT_EQ(depth.sizes(), expected.sizes());
  EXPECT_LE((depth - expected).abs().max().item<float>(), 1e-4);
}

}  // namespace
}  // namespace depth::model
