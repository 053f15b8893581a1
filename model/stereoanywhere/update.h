// The recurrent update of RAFT-Stereo as extended by Stereo Anywhere: a motion
// encoder over the stereo and mono correlation lookups and the current
// disparity, and ConvGRUs at three resolutions.
#ifndef DEPTH_MODEL_STEREOANYWHERE_UPDATE_H_
#define DEPTH_MODEL_STEREOANYWHERE_UPDATE_H_

#include <cstdint>
#include <vector>

#include <torch/nn/module.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/pimpl.h>
#include <torch/types.h>

namespace depth::model {

// Context contributions to the gates of one GRU, computed once: z and r
// stacked along channels (B x 2 hidden x H x W), and q.
struct GateContext {
  torch::Tensor zr;
  torch::Tensor q;
};

class ConvGRUImpl : public torch::nn::Module {
 public:
  ConvGRUImpl(int64_t hidden_dim, int64_t input_dim);

  // h: B x hidden x H x W; inputs are concatenated along channels.
  torch::Tensor forward(const torch::Tensor& h, const GateContext& context,
                        const std::vector<torch::Tensor>& inputs);
  // Stacks convz and convr's weights once, in `dtype` (what the runs
  // convolve in), so that no iteration concatenates and casts them; called
  // again after the weights or their device change. Not thread-safe; forward
  // only reads the stack, and concatenates the weights itself when the stack
  // does not match (another dtype or device, weights loaded since).
  void FuseGateWeights(c10::ScalarType dtype);

 private:
  int64_t GateWeightVersions() const;

  torch::nn::Conv2d convz_{nullptr};
  torch::nn::Conv2d convr_{nullptr};
  torch::nn::Conv2d convq_{nullptr};
  // Not parameters: derived from convz and convr, absent from state dicts.
  torch::Tensor zr_weight_;
  torch::Tensor zr_bias_;
  // The weights' versions when stacked (in-place loads bump them).
  int64_t zr_versions_ = -1;
};
TORCH_MODULE(ConvGRU);

class BasicMotionEncoderImpl : public torch::nn::Module {
 public:
  BasicMotionEncoderImpl(int64_t corr_planes, int64_t output_dim);

  // flow: B x 2 x H x W; corr, corr_mono: B x corr_planes x H x W.
  // Returns B x output_dim x H x W (the flow in the last two channels), in
  // the dtype its convolutions computed in.
  torch::Tensor forward(const torch::Tensor& flow, const torch::Tensor& corr,
                        const torch::Tensor& corr_mono);

 private:
  torch::nn::Conv2d convc1_{nullptr};
  torch::nn::Conv2d convc2_{nullptr};
  torch::nn::Conv2d convf1_{nullptr};
  torch::nn::Conv2d convf2_{nullptr};
  torch::nn::Conv2d conv_{nullptr};
};
TORCH_MODULE(BasicMotionEncoder);

// conv3x3 - relu - conv3x3.
class UpdateHeadImpl : public torch::nn::Module {
 public:
  UpdateHeadImpl(int64_t input_dim, int64_t hidden_dim, int64_t output_dim);

  torch::Tensor forward(const torch::Tensor& x);

 private:
  torch::nn::Conv2d conv1_{nullptr};
  torch::nn::Conv2d conv2_{nullptr};
};
TORCH_MODULE(UpdateHead);

class BasicMultiUpdateBlockImpl : public torch::nn::Module {
 public:
  BasicMultiUpdateBlockImpl(int64_t corr_planes, int64_t encoder_output_dim,
                            int64_t hidden_dim, int64_t n_downsample);

  // One update of the hidden states `net` (finest first, updated in place,
  // coarsest level first). Returns the flow delta (B x 2 x H x W).
  torch::Tensor forward(std::vector<torch::Tensor>& net,
                        const std::vector<GateContext>& context,
                        const torch::Tensor& corr,
                        const torch::Tensor& corr_mono,
                        const torch::Tensor& flow);

  // For the runs, after loading weights: ConvGRU::FuseGateWeights of each
  // level, and every convolution's weights channels-last like the maps they
  // convolve (else each call copies them into that layout). Not thread-safe.
  void PrepareWeights(c10::ScalarType dtype);
  // Logits of the convex-upsampling weights from the finest hidden state:
  // B x (9 * factor^2) x H x W, already scaled by 0.25.
  torch::Tensor UpsampleMask(const torch::Tensor& net0);

 private:
  BasicMotionEncoder encoder_{nullptr};
  ConvGRU gru08_{nullptr};
  ConvGRU gru16_{nullptr};
  ConvGRU gru32_{nullptr};
  UpdateHead flow_head_{nullptr};
  torch::nn::Sequential mask_{nullptr};
};
TORCH_MODULE(BasicMultiUpdateBlock);

}  // namespace depth::model

#endif  // DEPTH_MODEL_STEREOANYWHERE_UPDATE_H_
