#include "model/stereoanywhere/guidance.h"

#include <cmath>
#include <limits>

#include <torch/torch.h>

namespace depth::model {
namespace {

namespace F = torch::nn::functional;

constexpr int64_t kLeftAxis = 3;   // W_left of a B x 1 x H x W x W volume
constexpr int64_t kRightAxis = 4;  // W_right

// Pixel index along the width of a B x 1 x H x W map (broadcastable).
torch::Tensor ColumnIndex(int64_t width, const torch::TensorOptions& options) {
  return torch::arange(width, options).view({1, 1, 1, width});
}

// Expected index along `axis` under the softmax of the volume: B x 1 x H x W.
torch::Tensor ExpectedMatch(const torch::Tensor& volume, int64_t axis) {
  const int64_t size = volume.size(axis);
  std::vector<int64_t> shape(5, 1);
  shape[axis] = size;
  const torch::Tensor index = torch::arange(size, volume.options()).view(shape);
  return (torch::softmax(volume, axis) * index).sum(axis);
}

torch::Tensor EntropyConfidence(const torch::Tensor& volume, int64_t axis) {
  const torch::Tensor probability = torch::softmax(volume, axis);
  const torch::Tensor entropy =
      -(probability * torch::log2(probability + 1e-6)).sum(axis) /
      std::log2(static_cast<double>(volume.size(axis)));
  return 1 - entropy;
}

// Samples `image` at x - disparity (x + disparity when `to_right`), with the
// official normalisation by W and H (not W - 1, H - 1) under align_corners.
torch::Tensor Warp(const torch::Tensor& disparity, const torch::Tensor& image,
                   bool to_right) {
  const int64_t batch = disparity.size(0), height = disparity.size(2),
                width = disparity.size(3);
  const torch::Tensor x = ColumnIndex(width, disparity.options())
                              .view({1, 1, width})
                              .expand({batch, height, width});
  const torch::Tensor y = torch::arange(height, disparity.options())
                              .view({1, height, 1})
                              .expand({batch, height, width});
  const torch::Tensor d = disparity.squeeze(1);
  const torch::Tensor grid =
      2 * torch::stack({(to_right ? x + d : x - d) / static_cast<double>(width),
                        y / static_cast<double>(height)},
                       -1) -
      1;
  return torch::grid_sampler(image, grid, /*bilinear*/ 0, /*zeros*/ 0,
                             /*align_corners=*/true);
}

}  // namespace

torch::Tensor EstimateNormals(const torch::Tensor& depth, double gain) {
  const torch::Tensor padded = torch::replication_pad2d(gain * depth, {1, 1, 1, 1});
  const int64_t height = depth.size(2), width = depth.size(3);
  using torch::indexing::Slice;
  const torch::Tensor dx =
      padded.index({Slice(), Slice(), Slice(1, height + 1), Slice(2, width + 2)}) -
      padded.index({Slice(), Slice(), Slice(1, height + 1), Slice(0, width)});
  const torch::Tensor dy =
      padded.index({Slice(), Slice(), Slice(2, height + 2), Slice(1, width + 1)}) -
      padded.index({Slice(), Slice(), Slice(0, height), Slice(1, width + 1)});
  const torch::Tensor normals = torch::cat({-dx, -dy, torch::ones_like(dx)}, 1);
  return normals / torch::linalg_vector_norm(normals, 2, torch::IntArrayRef{1}, true);
}

torch::Tensor DepthBins(const torch::Tensor& depth, int64_t bins) {
  std::vector<torch::Tensor> masks;
  for (int64_t i = 0; i < bins; ++i) {
    masks.push_back(((depth < static_cast<double>(i + 1) / bins) &
                     (depth >= static_cast<double>(i) / bins))
                        .to(depth.scalar_type()));
  }
  return torch::cat(masks, 1);
}

torch::Tensor LeftDisparity(const torch::Tensor& volume) {
  return ColumnIndex(volume.size(kLeftAxis), volume.options()) -
         ExpectedMatch(volume, kRightAxis);
}

torch::Tensor RightDisparity(const torch::Tensor& volume) {
  return ExpectedMatch(volume, kLeftAxis) -
         ColumnIndex(volume.size(kRightAxis), volume.options());
}

torch::Tensor LeftEntropyConfidence(const torch::Tensor& volume) {
  return EntropyConfidence(volume, kRightAxis);
}

torch::Tensor RightEntropyConfidence(const torch::Tensor& volume) {
  return EntropyConfidence(volume, kLeftAxis);
}

std::pair<torch::Tensor, torch::Tensor> SoftLeftRightCheck(
    const torch::Tensor& disparity_left, const torch::Tensor& disparity_right,
    double threshold) {
  const double normaliser = std::log(1 + std::exp(threshold));
  const torch::Tensor left_seen_from_right =
      Warp(torch::relu(disparity_right), disparity_left, /*to_right=*/true);
  const torch::Tensor right_seen_from_left =
      Warp(torch::relu(disparity_left), disparity_right, /*to_right=*/false);
  const auto consistency = [&](const torch::Tensor& d, const torch::Tensor& warped) {
    return torch::softplus(-torch::abs(d - warped) + threshold) / normaliser;
  };
  return {consistency(disparity_left, right_seen_from_left),
          consistency(disparity_right, left_seen_from_right)};
}

std::pair<torch::Tensor, torch::Tensor> FitScaleShift(const torch::Tensor& mono,
                                                      const torch::Tensor& disparity,
                                                      const torch::Tensor& confidence) {
  // The 2x2 normal equations of min || w (s |m| + t) - w |d| || over the
  // inliers, in double and batched: no host syncs (masked_select, a solver
  // per pair), and the same answer on every device when the system is rank
  // deficient (a blank wall: constant mono), where CPU lstsq returns the
  // minimum-norm solution and CUDA's, without pivoting, NaN.
  const int64_t batch = mono.size(0);
  // The inliers in float, as the reference picks them.
  const torch::Tensor d_float = torch::relu(disparity.reshape({batch, -1}).to(torch::kFloat));
  const torch::Tensor inliers = (torch::quantile(d_float, 0.2, 1, true) <= d_float) &
                                (d_float <= torch::quantile(d_float, 0.9, 1, true));
  const torch::Tensor m = mono.reshape({batch, -1}).to(torch::kFloat).to(torch::kDouble).abs();
  const torch::Tensor d = d_float.to(torch::kDouble);
  const torch::Tensor c = confidence.reshape({batch, -1}).to(torch::kFloat).to(torch::kDouble).abs();
  // Squared weights: (sqrt(0.9 |c| + 0.1))^2, zero outside the inliers.
  const torch::Tensor w2 = (c * (1 - 0.1) + 0.1) * inliers;
  const torch::Tensor gmm = (w2 * m * m).sum(1), gm1 = (w2 * m).sum(1), g11 = w2.sum(1);
  const torch::Tensor bm = (w2 * m * d).sum(1), b1 = (w2 * d).sum(1);
  const torch::Tensor det = gmm * g11 - gm1 * gm1;
  const torch::Tensor full_scale = (g11 * bm - gm1 * b1) / det;
  const torch::Tensor full_shift = (gmm * b1 - gm1 * bm) / det;
  // Rank as lstsq decides it: singular values of the weighted design matrix
  // below rcond = eps(float) * rows of the largest count as zero, i.e. Gram
  // eigenvalues below rcond^2 of the largest.
  const torch::Tensor half_trace = (gmm + g11) / 2;
  const torch::Tensor spread = torch::sqrt(((gmm - g11) / 2).square() + gm1.square());
  const torch::Tensor largest = half_trace + spread;
  const torch::Tensor smallest = half_trace - spread;
  const torch::Tensor rows = inliers.sum(1).to(torch::kDouble).clamp_min(2);
  const torch::Tensor rcond = std::numeric_limits<float>::epsilon() * rows;
  const torch::Tensor rank_one = smallest <= rcond.square() * largest;
  // Rank one: the projection of the right-hand side on the leading
  // eigenvector (the minimum-norm least-squares solution).
  const torch::Tensor use_first = gmm >= g11;
  torch::Tensor vm = torch::where(use_first, largest - g11, gm1);
  torch::Tensor v1 = torch::where(use_first, gm1, largest - gmm);
  const torch::Tensor norm = torch::sqrt(vm.square() + v1.square());
  const torch::Tensor degenerate = norm <= 0;  // no inliers at all: (0, 0)
  vm = torch::where(degenerate, torch::zeros_like(vm), vm / norm);
  v1 = torch::where(degenerate, torch::zeros_like(v1), v1 / norm);
  const torch::Tensor along =
      torch::where(degenerate, torch::zeros_like(largest), (vm * bm + v1 * b1) / largest);
  const torch::Tensor scale = torch::where(rank_one, along * vm, full_scale);
  const torch::Tensor shift = torch::where(rank_one, along * v1, full_shift);
  return {scale.to(mono.scalar_type()).contiguous(), shift.to(mono.scalar_type()).contiguous()};
}

torch::Tensor MirrorConfidence(const torch::Tensor& stereo_disparity,
                               const torch::Tensor& mono_disparity,
                               const torch::Tensor& stereo_confidence,
                               const torch::Tensor& mono_confidence,
                               double threshold) {
  constexpr double kStepGain = 20;
  const torch::Tensor mono_nearer =
      torch::sigmoid(kStepGain * (mono_disparity - stereo_disparity));
  const torch::Tensor both_confident_mono_nearer =
      stereo_confidence * mono_confidence * mono_nearer;
  const torch::Tensor only_mono_confident = (1 - stereo_confidence) * mono_confidence;
  const torch::Tensor mono_is_better =
      both_confident_mono_nearer + only_mono_confident -
      both_confident_mono_nearer * only_mono_confident;
  return torch::sigmoid(kStepGain * (mono_is_better - threshold));
}

torch::Tensor TruncationVolume(const torch::Tensor& disparity,
                               const torch::Tensor& confidence,
                               double attenuation) {
  const int64_t width = disparity.size(3);
  const torch::Tensor c = confidence.unsqueeze(4);
  // Signed distance of right pixel k from the mono match j - d of left pixel j.
  const torch::Tensor center =
      (ColumnIndex(width, disparity.options()) - disparity).unsqueeze(4);
  const torch::Tensor distance =
      center - torch::arange(width, disparity.options()).view({1, 1, 1, 1, width});
  return (1 - c) + c * (torch::sigmoid(distance) * (1 - attenuation) + attenuation);
}

torch::Tensor ConvexUpsample(const torch::Tensor& flow, const torch::Tensor& mask,
                             int64_t factor) {
  const int64_t batch = flow.size(0), channels = flow.size(1),
                height = flow.size(2), width = flow.size(3);
  const torch::Tensor weights =
      torch::softmax(mask.reshape({batch, 1, 9, factor, factor, height, width}), 2);
  const torch::Tensor neighbours =
      F::unfold(factor * flow, F::UnfoldFuncOptions({3, 3}).padding(1))
          .view({batch, channels, 9, 1, 1, height, width});
  return (weights * neighbours)
      .sum(2)
      .permute({0, 1, 4, 2, 5, 3})
      .reshape({batch, channels, factor * height, factor * width});
}

}  // namespace depth::model
