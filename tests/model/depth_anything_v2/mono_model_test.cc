#include "model/depth_anything_v2/mono_model.h"

#include <algorithm>
#include <cstdio>
#include <string>
#include <thread>
#include <vector>

#include <ATen/Parallel.h>
#include <ATen/autocast_mode.h>
#include <gtest/gtest.h>
#include <torch/torch.h>

#include "model/checkpoint/checkpoint.h"
#include "tests/support/fixtures.h"

namespace depth::model {
namespace {

// bf16 against fp32 on the fixture's normalised (0..1) mono maps: measured
// mean 0.0178, max 0.137, as the reference under torch.autocast("cpu",
// bfloat16) gives (seeded, untrained weights); the bounds leave room for
// other CPUs' kernels.
constexpr float kBf16MeanTolerance = 0.03f;
constexpr float kBf16MaxTolerance = 0.25f;

float MaxAbsDiff(const torch::Tensor& a, const torch::Tensor& b) {
  EXPECT_EQ(a.sizes(), b.sizes());
  return (a - b).abs().max().item<float>();
}

// The fixture pair as one [left, right] batch of float RGB in [0, 1].
torch::Tensor FixturePair(const NamedTensors& fixture) {
  return torch::cat({fixture.at("left_u8"), fixture.at("right_u8")}).to(torch::kFloat) /
         255;
}

TEST(NormalizePairJointlyTest, SharesMinAndMaxWithinEachPair) {
  const torch::Tensor left = torch::tensor({0.f, 1.f, 2.f, 3.f, 5.f, 5.f, 5.f, 5.f})
                                 .view({2, 2, 2});
  const torch::Tensor right = torch::tensor({4.f, 6.f, 7.f, 8.f, 6.f, 7.f, 9.f, 9.f})
                                  .view({2, 2, 2});
  const auto [l, r] = NormalizePairJointly(left, right);
  // Pair 0 spans [0, 8], pair 1 [5, 9].
  EXPECT_TRUE(l[0].allclose(left[0] / 8));
  EXPECT_TRUE(r[0].allclose(right[0] / 8));
  EXPECT_TRUE(l[1].allclose(torch::zeros({2, 2})));
  EXPECT_TRUE(r[1].allclose((right[1] - 5) / 4));
}

TEST(NormalizePairJointlyTest, ConstantPairGivesZeros) {
  const torch::Tensor flat = torch::full({1, 3, 4}, 2.5f);
  const auto [l, r] = NormalizePairJointly(flat, flat);
  EXPECT_EQ(l.abs().max().item<float>(), 0);
  EXPECT_EQ(r.abs().max().item<float>(), 0);
}

TEST(NormalizePairJointlyTest, RejectsMismatchedViews) {
  EXPECT_THROW(NormalizePairJointly(torch::zeros({1, 4, 4}), torch::zeros({1, 4, 5})),
               MonoModelError);
}

TEST(NormalizeEachTest, EachMapAlone) {
  const torch::Tensor raw = torch::tensor({1.f, 3.f, 10.f, 20.f}).view({2, 1, 2});
  const torch::Tensor normalized = NormalizeEach(raw);
  EXPECT_TRUE(normalized.allclose(torch::tensor({0.f, 1.f, 0.f, 1.f}).view({2, 1, 2})));
}

TEST(TorchScriptVfmTest, MatchesRecordedOutputs) {
  DEPTH_REQUIRE_FIXTURE(module_path, "tiny_vfm.torchscript.pt");
  DEPTH_REQUIRE_FIXTURE(expected_path, "tiny_vfm_expected.safetensors");
  const NamedTensors expected = ReadSafetensors(expected_path).tensors;
  const auto vfm = LoadTorchScriptVfm(module_path, torch::kCPU);
  EXPECT_EQ(vfm->Name(), "torchscript:tiny_vfm.torchscript.pt");
  EXPECT_EQ(vfm->Encoder(), "");

  const torch::Tensor raw = vfm->PredictRaw(FixturePair(expected));
  EXPECT_LE(MaxAbsDiff(raw, expected.at("raw")), 1e-4);
  EXPECT_LE(MaxAbsDiff(NormalizeEach(raw), expected.at("normalized_per_image")), 1e-4);
  const auto [left, right] = NormalizePairJointly(raw.slice(0, 0, 1), raw.slice(0, 1, 2));
  EXPECT_LE(MaxAbsDiff(torch::cat({left, right}), expected.at("normalized_joint_pair")),
            1e-4);
}

// The server calls one model from several worker threads.
TEST(TorchScriptVfmTest, ConcurrentCallsAgree) {
  DEPTH_REQUIRE_FIXTURE(module_path, "tiny_vfm.torchscript.pt");
  DEPTH_REQUIRE_FIXTURE(expected_path, "tiny_vfm_expected.safetensors");
  const torch::Tensor input = FixturePair(ReadSafetensors(expected_path).tensors);
  const auto vfm = LoadTorchScriptVfm(module_path, torch::kCPU);
  const torch::Tensor expected = vfm->PredictRaw(input);
  std::vector<torch::Tensor> results(4);
  std::vector<std::thread> workers;
  for (auto& result : results) {
    workers.emplace_back([&vfm, &input, &result] { result = vfm->PredictRaw(input); });
  }
  for (auto& worker : workers) worker.join();
  for (const auto& result : results) EXPECT_TRUE(result.equal(expected));
}

TEST(TorchScriptVfmTest, RejectsBadInputAndMissingFile) {
  DEPTH_REQUIRE_FIXTURE(module_path, "tiny_vfm.torchscript.pt");
  const auto vfm = LoadTorchScriptVfm(module_path, torch::kCPU);
  EXPECT_THROW(vfm->PredictRaw(torch::zeros({1, 1, 8, 8})), MonoModelError);
  EXPECT_THROW(vfm->PredictRaw(torch::zeros({1, 3, 8, 8}, torch::kByte)), MonoModelError);
  EXPECT_THROW(LoadTorchScriptVfm(module_path + ".absent", torch::kCPU), MonoModelError);
}

// The whole monocular path of the reference: images -> resize to 266 x 392 ->
// Depth Anything v2 -> bilinear back to 100 x 150 -> joint pair normalisation.
TEST(DepthAnythingV2VfmTest, MatchesReferenceMonoMaps) {
  DEPTH_REQUIRE_FIXTURE(weights, "depth_anything_v2_vits_seeded.pth");
  DEPTH_REQUIRE_FIXTURE(pipeline, "pipeline_shared.safetensors");
  at::set_num_threads(2);
  const SafetensorsContents fixture = ReadSafetensors(pipeline);
  const int input_size = std::stoi(fixture.metadata.at("mono_input_size"));
  const auto vfm = LoadDepthAnythingV2(weights, input_size, torch::kCPU);
  EXPECT_EQ(vfm->Name(), "depth_anything_v2_vits");
  EXPECT_EQ(vfm->Encoder(), "vits");
  EXPECT_EQ(vfm->Convention(), "stereo_anywhere");

  const torch::Tensor raw = vfm->PredictRaw(FixturePair(fixture.tensors));
  ASSERT_EQ(raw.sizes(), (std::vector<int64_t>{2, 100, 150}));
  const auto [left, right] = NormalizePairJointly(raw.slice(0, 0, 1), raw.slice(0, 1, 2));
  EXPECT_LE(MaxAbsDiff(left.unsqueeze(1), fixture.tensors.at("mono_left")), 1e-4);
  EXPECT_LE(MaxAbsDiff(right.unsqueeze(1), fixture.tensors.at("mono_right")), 1e-4);
}

// bf16 autocast stays close to the fp32 maps (the fixture's normalised maps
// are in [0, 1]) and leaves the calling thread's autocast state as it was.
TEST(DepthAnythingV2VfmTest, BFloat16StaysCloseToFloat32) {
  DEPTH_REQUIRE_FIXTURE(weights, "depth_anything_v2_vits_seeded.pth");
  DEPTH_REQUIRE_FIXTURE(pipeline, "pipeline_shared.safetensors");
  at::set_num_threads(2);
  const SafetensorsContents fixture = ReadSafetensors(pipeline);
  const int input_size = std::stoi(fixture.metadata.at("mono_input_size"));
  const auto vfm =
      LoadDepthAnythingV2(weights, input_size, torch::kCPU, Precision::kBFloat16);

  const torch::Tensor raw = vfm->PredictRaw(FixturePair(fixture.tensors));
  EXPECT_FALSE(at::autocast::is_cpu_enabled());
  ASSERT_EQ(raw.scalar_type(), torch::kFloat);
  const auto [left, right] = NormalizePairJointly(raw.slice(0, 0, 1), raw.slice(0, 1, 2));
  const torch::Tensor expected =
      torch::cat({fixture.tensors.at("mono_left"), fixture.tensors.at("mono_right")});
  const torch::Tensor error = (torch::cat({left, right}).unsqueeze(1) - expected).abs();
  std::printf("bf16 vs fp32 mono maps: max_abs=%.4g mean_abs=%.4g\n",
              error.max().item<float>(), error.mean().item<float>());
  EXPECT_LE(error.mean().item<float>(), kBf16MeanTolerance);
  EXPECT_LE(error.max().item<float>(), kBf16MaxTolerance);
}

TEST(DepthAnythingV2VfmTest, BFloat16LowersTheProductWeightsOnceAndOnlyThose) {
  DepthAnythingV2 net(DepthAnythingV2ConfigFor("vits"));
  const auto bf16 = WrapDepthAnythingV2(net, 28, torch::kCPU, Precision::kBFloat16);
  const BlockImpl& block = net->pretrained->blocks->at<BlockImpl>(0);
  EXPECT_EQ(block.attn->qkv->weight.scalar_type(), torch::kBFloat16);
  EXPECT_EQ(block.mlp->fc2->bias.scalar_type(), torch::kBFloat16);
  EXPECT_EQ(net->depth_head->scratch->output_conv1->weight.scalar_type(), torch::kBFloat16);
  EXPECT_EQ(block.norm1->weight.scalar_type(), torch::kFloat);
  EXPECT_EQ(block.ls1->gamma.scalar_type(), torch::kFloat);
  EXPECT_EQ(net->pretrained->pos_embed.scalar_type(), torch::kFloat);
  // A second bf16 model (the other convention) shares it; fp32 cannot.
  EXPECT_NO_THROW(WrapDepthAnythingV2(net, 28, torch::kCPU, Precision::kBFloat16,
                                      MonoConvention::kUpstream));
  EXPECT_THROW(WrapDepthAnythingV2(net, 28, torch::kCPU, Precision::kFloat32), MonoModelError);
  EXPECT_EQ(bf16->PredictRaw(torch::rand({1, 3, 20, 30})).scalar_type(), torch::kFloat);
}

// Section 9 of REFERENCE.md: upstream infer_image on a crop of aloeL.jpg as
// OpenCV reads it (BGR), seeded vits weights, input size 266.
TEST(DepthAnythingV2VfmTest, UpstreamConventionMatchesUpstreamInferImage) {
  DEPTH_REQUIRE_FIXTURE(weights, "depth_anything_v2_vits_seeded.pth");
  DEPTH_REQUIRE_FIXTURE(upstream, "mono_upstream_shared.safetensors");
  at::set_num_threads(2);
  const SafetensorsContents fixture = ReadSafetensors(upstream);
  const int input_size = std::stoi(fixture.metadata.at("input_size"));
  const torch::Tensor rgb01 = fixture.tensors.at("image_bgr_u8")
                                  .flip({2})
                                  .permute({2, 0, 1})
                                  .unsqueeze(0)
                                  .to(torch::kFloat) /
                              255;
  const auto vfm = LoadDepthAnythingV2(weights, input_size, torch::kCPU,
                                       Precision::kFloat32, MonoConvention::kUpstream);
  EXPECT_EQ(vfm->Convention(), "upstream");
  const torch::Tensor raw = vfm->PredictRaw(rgb01);
  const torch::Tensor expected_raw = fixture.tensors.at("raw_depth").unsqueeze(0);
  ASSERT_EQ(raw.sizes(), expected_raw.sizes());
  const float raw_diff = MaxAbsDiff(raw, expected_raw);
  const float raw_scale = expected_raw.abs().max().item<float>();
  const float mono_diff = MaxAbsDiff(NormalizeEach(raw), fixture.tensors.at("mono").unsqueeze(0));
  std::printf("upstream: raw max_abs=%.3g (of %.3g), normalised max_abs=%.3g\n", raw_diff,
              raw_scale, mono_diff);
  EXPECT_LE(mono_diff, 1e-4);
  EXPECT_LE(raw_diff, 1e-4 * std::max(1.0f, raw_scale));

  // Stereo Anywhere's copy on the same weights is another map.
  const auto stereo_vfm = WrapDepthAnythingV2(LoadDepthAnythingV2Network(weights), input_size,
                                              torch::kCPU);
  EXPECT_EQ(stereo_vfm->Convention(), "stereo_anywhere");
  EXPECT_GT(MaxAbsDiff(NormalizeEach(stereo_vfm->PredictRaw(rgb01)),
                       fixture.tensors.at("mono").unsqueeze(0)),
            1e-2);
}

TEST(DepthAnythingV2VfmTest, Fp16IsRefusedOffCudaBeforeTheFileIsRead) {
  EXPECT_THROW(LoadDepthAnythingV2("absent.pth", 266, torch::kCPU, Precision::kFloat16),
               PrecisionError);
}

TEST(DepthAnythingV2VfmTest, RejectsNonCheckpoint) {
  DEPTH_REQUIRE_FIXTURE(not_weights, "tiny_vfm_expected.safetensors");
  EXPECT_THROW(LoadDepthAnythingV2(not_weights, 266, torch::kCPU), CheckpointError);
}

}  // namespace
}  // namespace depth::model
