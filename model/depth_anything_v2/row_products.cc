#include "model/depth_anything_v2/row_products.h"

#include <algorithm>
#include <vector>

#include <ATen/Context.h>
#include <ATen/autocast_mode.h>
#include <ATen/ops/addmm.h>
#include <ATen/ops/conv2d.h>
#include <ATen/ops/mm.h>

namespace depth::model {

torch::Tensor RowsTimesTransposed(const torch::Tensor& rows, const torch::Tensor& weight,
                                  const torch::Tensor& bias, torch::Tensor buffer) {
  // Under CPU autocast, oneDNN's bf16 matmul beat its bf16 convolutions on
  // the attention's thin products (64 channels on one side), not on the
  // linear layers.
  const bool thin = std::min(rows.size(1), weight.size(0)) <= 64;
  if (!rows.device().is_cpu() || !at::hasMKLDNN() || (at::autocast::is_cpu_enabled() && thin)) {
    if (bias.defined()) return at::addmm(bias, rows, weight.t());
    if (!buffer.defined()) return at::mm(rows, weight.t());
    torch::Tensor out = buffer.narrow(0, 0, rows.size(0));
    return at::mm_out(out, rows, weight.t());
  }
  const torch::Tensor dense = rows.contiguous();
  const int64_t r = dense.size(0), k = dense.size(1), n = weight.size(0);
  // R x K rows are the 1 x K x R x 1 channels-last image; strides of the
  // size-1 width included, so that the convolution sees channels-last and
  // keeps its output channels-last: R x N rows again.
  const torch::Tensor image = dense.as_strided({1, k, r, 1}, {r * k, 1, k, k});
  const torch::Tensor out = at::conv2d(image, weight.contiguous().view({n, k, 1, 1}), bias);
  return out.squeeze(3).squeeze(0).t();
}

torch::Tensor LinearOnRows(const torch::Tensor& x, const torch::Tensor& weight,
                           const torch::Tensor& bias) {
  std::vector<int64_t> sizes = x.sizes().vec();
  sizes.back() = weight.size(0);
  return RowsTimesTransposed(x.reshape({-1, x.size(-1)}), weight, bias).view(sizes);
}

}  // namespace depth::model
