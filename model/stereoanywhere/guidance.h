// The closed-form steps of Stereo Anywhere between its networks: monocular
// normals and depth bins, disparities and confidences read off correlation
// volumes, the soft left-right check, the scale/shift fit of the monocular
// maps, the mirror-aware truncation volume and convex upsampling.
//
// Maps are B x 1 x H x W and volumes B x 1 x H x W_left x W_right, at the
// low (1/4) resolution unless said otherwise.
#ifndef DEPTH_MODEL_STEREOANYWHERE_GUIDANCE_H_
#define DEPTH_MODEL_STEREOANYWHERE_GUIDANCE_H_

#include <cstdint>
#include <utility>

#include <torch/types.h>

namespace depth::model {

// Unit normals of the surface gain * depth (central differences, replicated
// borders): B x 3 x H x W.
torch::Tensor EstimateNormals(const torch::Tensor& depth, double gain);

// B x bins x H x W: bin n is 1 where n / bins <= depth < (n + 1) / bins.
torch::Tensor DepthBins(const torch::Tensor& depth, int64_t bins);

// Soft-argmax disparities: left pixel j minus the expected right match, and
// the expected left match minus right pixel k.
torch::Tensor LeftDisparity(const torch::Tensor& volume);
torch::Tensor RightDisparity(const torch::Tensor& volume);

// 1 - normalised entropy of the match distribution of each left (right) pixel.
torch::Tensor LeftEntropyConfidence(const torch::Tensor& volume);
torch::Tensor RightEntropyConfidence(const torch::Tensor& volume);

// Soft left-right consistency of a disparity pair, in (0, 1]: one map per view.
std::pair<torch::Tensor, torch::Tensor> SoftLeftRightCheck(
    const torch::Tensor& disparity_left, const torch::Tensor& disparity_right,
    double threshold);

// Weighted least squares fit of disparity ~ scale * mono + shift per pair
// (batch element) over all channels, on the pixels between the 20% and 90%
// quantiles of the (relu-ed) disparity, weighted by sqrt(0.9 conf + 0.1).
// Returns (scale, shift), each of shape B.
std::pair<torch::Tensor, torch::Tensor> FitScaleShift(const torch::Tensor& mono,
                                                      const torch::Tensor& disparity,
                                                      const torch::Tensor& confidence);

// Fuzzy evidence that the scaled mono map sees a nearer surface than stereo
// where both are trustworthy (mirrors, glass): sigmoid-stepped at threshold.
torch::Tensor MirrorConfidence(const torch::Tensor& stereo_disparity,
                               const torch::Tensor& mono_disparity,
                               const torch::Tensor& stereo_confidence,
                               const torch::Tensor& mono_confidence,
                               double threshold);

// Per left pixel, a volume factor that attenuates (down to `attenuation`)
// matches beyond the mono disparity, weighted by `confidence`.
torch::Tensor TruncationVolume(const torch::Tensor& disparity,
                               const torch::Tensor& confidence,
                               double attenuation);

// RAFT convex upsampling by `factor`: each output pixel is a softmax-weighted
// combination of the 3x3 low-res neighbours (mask: B x 9 factor^2 x H x W),
// values scaled by factor.
torch::Tensor ConvexUpsample(const torch::Tensor& flow, const torch::Tensor& mask,
                             int64_t factor);

}  // namespace depth::model

#endif  // DEPTH_MODEL_STEREOANYWHERE_GUIDANCE_H_
