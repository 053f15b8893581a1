#include "model/depth_anything_v2/preprocess.h"

#include <stdexcept>

#include <gtest/gtest.h>
#include <torch/torch.h>

#include "model/checkpoint/checkpoint.h"
#include "tests/support/fixtures.h"

namespace depth::model {
namespace {

// Expected sizes worked out by hand: s = max(T_h / H, T_w / W), each side
// round(s * side / 14) * 14 with ties to even, bumped up to the next multiple
// when below the target.
TEST(LowerBoundResizeShapeTest, FixtureCropRoundsTieDownToEven) {
  // s = 2.66: 266 stays; 150 * 2.66 = 399 = 28.5 * 14 -> 28 * 14.
  EXPECT_EQ(LowerBoundResizeShape({100, 150}, {266, 266}), (ImageSize{266, 392}));
}

TEST(LowerBoundResizeShapeTest, TieRoundsUpToEven) {
  // s = 1: 413 = 29.5 * 14 -> 30 * 14.
  EXPECT_EQ(LowerBoundResizeShape({266, 413}, {266, 266}), (ImageSize{266, 420}));
}

TEST(LowerBoundResizeShapeTest, KittiSizedImage) {
  // s = 518 / 375: 1242 * s = 1715.63 = 122.54 * 14 -> 123 * 14.
  EXPECT_EQ(LowerBoundResizeShape({375, 1242}, {518, 518}), (ImageSize{518, 1722}));
}

TEST(LowerBoundResizeShapeTest, RoundsUpWhenNearestFallsBelowTarget) {
  // 510 = 36.43 * 14: nearest is 504 < 510, so 37 * 14.
  EXPECT_EQ(LowerBoundResizeShape({100, 100}, {510, 510}), (ImageSize{518, 518}));
}

TEST(LowerBoundResizeShapeTest, SquareImageAtTrainingSize) {
  EXPECT_EQ(LowerBoundResizeShape({200, 200}, {518, 518}), (ImageSize{518, 518}));
}

TEST(LowerBoundResizeShapeTest, PortraitImageSwapsTarget) {
  // Target 266 x 532 becomes 532 x 266 for H > W: s = max(532/300, 266/200)
  // = 1.773; 200 * s = 354.67 = 25.33 * 14 -> 25 * 14. Without the swap it
  // would be 798 x 532.
  EXPECT_EQ(LowerBoundResizeShape({300, 200}, {266, 532}), (ImageSize{532, 350}));
  // Landscape keeps the target as given: s = max(266/200, 532/300) = 1.773,
  // 200 * s -> 350.
  EXPECT_EQ(LowerBoundResizeShape({200, 300}, {266, 532}), (ImageSize{350, 532}));
}

TEST(LowerBoundResizeShapeTest, RejectsEmptySizes) {
  EXPECT_THROW(LowerBoundResizeShape({0, 10}, {266, 266}), std::invalid_argument);
  EXPECT_THROW(LowerBoundResizeShape({10, 10}, {266, 0}), std::invalid_argument);
}

TEST(PrepareVfmInputTest, NormalisesWithImageNetStatistics) {
  // A constant image stays constant through bicubic resizing.
  const torch::Tensor gray = torch::full({1, 3, 4, 6}, 0.5f);
  const torch::Tensor input = PrepareVfmInput(gray, {14, 28});
  ASSERT_EQ(input.sizes(), (std::vector<int64_t>{1, 3, 14, 28}));
  const float expected[3] = {(0.5f - 0.485f) / 0.229f, (0.5f - 0.456f) / 0.224f,
                             (0.5f - 0.406f) / 0.225f};
  for (int c = 0; c < 3; ++c) {
    EXPECT_NEAR(input[0][c].min().item<float>(), expected[c], 1e-5);
    EXPECT_NEAR(input[0][c].max().item<float>(), expected[c], 1e-5);
  }
}

TEST(PrepareVfmInputTest, RejectsNonRgb) {
  EXPECT_THROW(PrepareVfmInput(torch::zeros({1, 1, 4, 4}), {14, 14}),
               std::invalid_argument);
}

TEST(PrepareVfmInputTest, MatchesReferenceOnFixturePair) {
  DEPTH_REQUIRE_FIXTURE(path, "pipeline_shared.safetensors");
  const NamedTensors fixture = ReadSafetensors(path).tensors;
  const torch::Tensor rgb01 =
      torch::cat({fixture.at("left_u8"), fixture.at("right_u8")}).to(torch::kFloat) / 255;
  const ImageSize size = LowerBoundResizeShape({rgb01.size(2), rgb01.size(3)}, {266, 266});
  const torch::Tensor input = PrepareVfmInput(rgb01, size);
  const torch::Tensor& expected = fixture.at("vfm_input");
  ASSERT_EQ(input.sizes(), expected.sizes());
  EXPECT_LE((input - expected).abs().max().item<float>(), 1e-5);
}

}  // namespace
}  // namespace depth::model
