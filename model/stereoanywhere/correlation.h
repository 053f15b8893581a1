// 1D (row-wise) all-pairs correlation volumes and their multi-level lookup.
#ifndef DEPTH_MODEL_STEREOANYWHERE_CORRELATION_H_
#define DEPTH_MODEL_STEREOANYWHERE_CORRELATION_H_

#include <cstdint>
#include <vector>

#include <torch/types.h>

namespace depth::model {

// Dot products of left and right feature vectors on the same row, divided by
// sqrt(channels): B x C x H x W1, B x C x H x W2 -> B x 1 x H x W1 x W2.
torch::Tensor RowCorrelation(const torch::Tensor& left, const torch::Tensor& right);

// A volume average-pooled by 2 along the right-pixel axis per level, sampled at
// 2 * radius + 1 integer offsets around a match by linear interpolation (zero
// outside the volume).
class CorrelationPyramid {
 public:
  // volume: B x 1 x H x W1 x W2.
  CorrelationPyramid(const torch::Tensor& volume, int64_t levels, int64_t radius);

  // x: B x 1 x H x W1, the matched right-pixel coordinate of each left pixel.
  // Returns B x (levels * (2 * radius + 1)) x H x W1, level-major. On the CPU
  // in fp32 one pass per pixel (LookupOnCpu), else LookupWithTensorOps.
  torch::Tensor Lookup(const torch::Tensor& x) const;
  // The same lookup as a sequence of tensor operations, on any device and
  // dtype; public so that tests hold the CPU pass to it bit for bit.
  torch::Tensor LookupWithTensorOps(const torch::Tensor& x) const;

 private:
  // LookupWithTensorOps's arithmetic, operation for operation in fp32,
  // without its thirty temporaries. A non-finite match gives NaN samples
  // (for a NaN match the tensor operations' gather index is undefined).
  torch::Tensor LookupOnCpu(const torch::Tensor& x) const;

  // All levels side by side: (B * H * W1) x (W2 + W2/2 + ...), so that one
  // gather samples every level.
  torch::Tensor levels_;
  // Per output channel (1 x levels * (2 radius + 1)): the sample's offset
  // from the scaled match, the scale 1 / 2^level, the level's last column and
  // its first column in levels_.
  torch::Tensor offsets_, scales_, last_columns_, first_columns_;
};
}  // namespace depth::model

#endif  // DEPTH_MODEL_STEREOANYWHERE_CORRELATION_H_
