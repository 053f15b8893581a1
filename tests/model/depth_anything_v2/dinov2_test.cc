#include "model/depth_anything_v2/dinov2.h"

#include <set>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>
#include <torch/torch.h>

namespace depth::model {
namespace {

constexpr int64_t kGrid = DinoVisionTransformerImpl::kPosEmbedGrid;

DinoVisionTransformer SmallVit() {
  torch::manual_seed(0);
  return DinoVisionTransformer(DinoV2Config{384, 12, 6});
}

TEST(DinoVisionTransformerTest, ParameterNamesFollowOfficialLayout) {
  const DinoVisionTransformer vit = SmallVit();
  std::set<std::string> names;
  for (const auto& item : vit->named_parameters()) names.insert(item.key());
  // 5 embedding tensors, 14 per block, the final norm's 2.
  EXPECT_EQ(names.size(), 5u + 12u * 14u + 2u);
  for (const char* name :
       {"cls_token", "pos_embed", "mask_token", "patch_embed.proj.weight",
        "blocks.0.attn.qkv.bias", "blocks.11.ls1.gamma", "blocks.11.mlp.fc2.weight",
        "blocks.11.ls2.gamma", "norm.bias"}) {
    EXPECT_EQ(names.count(name), 1u) << name;
  }
}

TEST(DinoVisionTransformerTest, TrainingGridKeepsTableAsIs) {
  const DinoVisionTransformer vit = SmallVit();
  EXPECT_TRUE(vit->InterpolatePosEncoding(kGrid, kGrid).is_same(vit->pos_embed));
}

TEST(DinoVisionTransformerTest, ResamplingUsesOffsetScaleFactor) {
  DinoVisionTransformer vit = SmallVit();
  torch::NoGradGuard no_grad;
  vit->pos_embed.normal_();  // zeros as constructed
  const int64_t grid_h = 19;
  const int64_t grid_w = 28;
  const torch::Tensor table = vit->InterpolatePosEncoding(grid_h, grid_w);
  const int64_t dim = vit->pos_embed.size(2);
  ASSERT_EQ(table.sizes(), (std::vector<int64_t>{1, 1 + grid_h * grid_w, dim}));
  EXPECT_TRUE(table.slice(1, 0, 1).equal(vit->pos_embed.slice(1, 0, 1)));

  // DINOv2 samples the 37 x 37 table with scale factors (grid + 0.1) / 37,
  // which is not the same as resizing to the grid.
  const torch::Tensor source =
      vit->pos_embed.slice(1, 1).reshape({1, kGrid, kGrid, dim}).permute({0, 3, 1, 2});
  const auto resampled = [&](c10::optional<double> scale_h, c10::optional<double> scale_w) {
    return at::upsample_bicubic2d(source, {grid_h, grid_w}, false, scale_h, scale_w)
        .permute({0, 2, 3, 1})
        .reshape({1, -1, dim});
  };
  const torch::Tensor patches = table.slice(1, 1);
  EXPECT_LE((patches - resampled((grid_h + 0.1) / kGrid, (grid_w + 0.1) / kGrid))
                .abs().max().item<float>(), 1e-6);
  EXPECT_GT((patches - resampled(c10::nullopt, c10::nullopt)).abs().max().item<float>(),
            1e-3);
}

TEST(DinoVisionTransformerTest, IntermediateLayersArePatchTokens) {
  DinoVisionTransformer vit = SmallVit();
  torch::NoGradGuard no_grad;
  const auto outputs = vit->GetIntermediateLayers(torch::rand({2, 3, 28, 42}), {2, 5, 8, 11});
  ASSERT_EQ(outputs.size(), 4u);
  for (const auto& tokens : outputs) {
    EXPECT_EQ(tokens.sizes(), (std::vector<int64_t>{2, 2 * 3, 384}));
  }
  // Each output passed through the final LayerNorm (unit weight, zero bias).
  EXPECT_NEAR(outputs[3].mean(-1).abs().max().item<float>(), 0, 1e-4);
}

TEST(DinoVisionTransformerTest, RejectsSidesNotMultipleOf14) {
  DinoVisionTransformer vit = SmallVit();
  EXPECT_THROW(vit->GetIntermediateLayers(torch::rand({1, 3, 28, 40}), {11}),
               std::invalid_argument);
}

}  // namespace
}  // namespace depth::model
