// ResizeCubicLikeOpenCv against cv::resize(INTER_CUBIC) itself, on float64
// images as upstream Depth Anything v2 resizes them (this test links OpenCV;
// model/ does not).
#include "model/depth_anything_v2/opencv_cubic_resize.h"

#include <stdexcept>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <torch/torch.h>

namespace depth::model {
namespace {

// Max abs difference between our resize and OpenCV's of a random H x W x 3
// float64 image in [0, 1].
double DiffToOpenCv(int height, int width, int out_height, int out_width) {
  const torch::Tensor hwc = torch::rand({height, width, 3}, torch::kDouble);
  const cv::Mat image(height, width, CV_64FC3, hwc.data_ptr<double>());
  cv::Mat resized;
  cv::resize(image, resized, cv::Size(out_width, out_height), 0, 0, cv::INTER_CUBIC);
  const torch::Tensor expected =
      torch::from_blob(resized.data, {out_height, out_width, 3}, torch::kDouble)
          .permute({2, 0, 1})
          .unsqueeze(0);
  const torch::Tensor ours =
      ResizeCubicLikeOpenCv(hwc.permute({2, 0, 1}).unsqueeze(0), out_height, out_width);
  EXPECT_EQ(ours.scalar_type(), torch::kDouble);
  return (ours - expected).abs().max().item<double>();
}

TEST(ResizeCubicLikeOpenCvTest, MatchesOpenCvUpscaling) {
  // The upstream fixture's crop at input size 266, and a non-integer ratio.
  EXPECT_LE(DiffToOpenCv(150, 210, 266, 378), 1e-12);
  EXPECT_LE(DiffToOpenCv(37, 53, 112, 98), 1e-12);
}

TEST(ResizeCubicLikeOpenCvTest, MatchesOpenCvDownscaling) {
  EXPECT_LE(DiffToOpenCv(300, 410, 266, 364), 1e-12);
  EXPECT_LE(DiffToOpenCv(64, 96, 17, 23), 1e-12);
}

TEST(ResizeCubicLikeOpenCvTest, RejectsBadShapes) {
  EXPECT_THROW(ResizeCubicLikeOpenCv(torch::rand({3, 8, 8}), 4, 4), std::invalid_argument);
  EXPECT_THROW(ResizeCubicLikeOpenCv(torch::rand({1, 3, 8, 8}), 0, 4),
               std::invalid_argument);
  EXPECT_THROW(ResizeCubicLikeOpenCv(torch::zeros({1, 3, 8, 8}, torch::kByte), 4, 4),
               std::invalid_argument);
}

}  // namespace
}  // namespace depth::model
