// The ViT's matrix products (linear layers, attention) on rows of features.
#ifndef DEPTH_MODEL_DEPTH_ANYTHING_V2_ROW_PRODUCTS_H_
#define DEPTH_MODEL_DEPTH_ANYTHING_V2_ROW_PRODUCTS_H_

#include <torch/types.h>

namespace depth::model {

// rows (R x K, any strides) times weight (N x K) transposed, plus bias (N, or
// undefined): R x N, contiguous. In fp32 on CPUs with oneDNN the product runs
// as a 1 x 1 convolution over the rows in channels-last layout: oneDNN's
// kernels were 1.5-2.4x faster than BLAS here on every shape of the ViT
// (inner size 64 to 1536); under CPU autocast too, except for the attention's
// thin products. Elsewhere (CUDA) it is a plain (add)mm, which autocast lowers.
// `buffer` (at least R x N, of the rows' dtype), if given, receives the (add)mm
// path's result, which is then a view of it: a loop over blocks of rows can
// reuse one allocation.
torch::Tensor RowsTimesTransposed(const torch::Tensor& rows, const torch::Tensor& weight,
                                  const torch::Tensor& bias = {}, torch::Tensor buffer = {});

// x (... x K) through a linear layer's weight (N x K) and bias: ... x N.
torch::Tensor LinearOnRows(const torch::Tensor& x, const torch::Tensor& weight,
                           const torch::Tensor& bias);

}  // namespace depth::model

#endif  // DEPTH_MODEL_DEPTH_ANYTHING_V2_ROW_PRODUCTS_H_
