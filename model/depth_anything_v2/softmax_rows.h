// Softmax along the rows of the ViT's attention logits.
#ifndef DEPTH_MODEL_DEPTH_ANYTHING_V2_SOFTMAX_ROWS_H_
#define DEPTH_MODEL_DEPTH_ANYTHING_V2_SOFTMAX_ROWS_H_

#include <torch/types.h>

namespace depth::model {

// rows (R x N) <- softmax(rows) along N, in place, on the calling thread (the
// attention calls it from each head's thread). For contiguous fp32 and bf16
// rows on CPUs with AVX-512 (F, BW, DQ, VL) it is an AVX-512 kernel: per row
// the max, then exp(x - max) and its sum, then the scaling, each row computed
// in fp32 whatever its dtype (bf16 rounded once, to nearest even, on the way
// out), exp by Cephes's expf polynomial. On the attention's 382 x 2,739
// blocks, both threads busy, it took 0.24 ms (fp32) and 0.25 ms (bf16) where
// ATen's softmax took 0.44 and 0.50; its error against the exact softmax
// equals ATen's (tested). Elsewhere (other dtypes, layouts, devices, CPUs) it
// is ATen's softmax.
void SoftmaxRowsInPlace(torch::Tensor& rows);

// Whether SoftmaxRowsInPlace runs its own kernel for `rows`.
bool SoftmaxRowsUsesOwnKernel(const torch::Tensor& rows);

}  // namespace depth::model

#endif  // DEPTH_MODEL_DEPTH_ANYTHING_V2_SOFTMAX_ROWS_H_
