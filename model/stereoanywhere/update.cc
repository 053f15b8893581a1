#include "model/stereoanywhere/update.h"

#include <torch/torch.h>

#include "model/precision.h"

namespace depth::model {
namespace {

namespace nn = torch::nn;
namespace F = torch::nn::functional;

nn::Conv2d MakeConv(int64_t in, int64_t out, int64_t kernel) {
  return nn::Conv2d(nn::Conv2dOptions(in, out, kernel).padding(kernel / 2));
}

torch::Tensor Pool2x(const torch::Tensor& x) {
  return torch::avg_pool2d(x, 3, /*stride=*/2, /*padding=*/1);
}

// Bilinear (align_corners) resize to `like`'s spatial size.
torch::Tensor ResizeLike(const torch::Tensor& x, const torch::Tensor& like) {
  return F::interpolate(x, F::InterpolateFuncOptions()
                               .size(std::vector<int64_t>{like.size(2),
                                                          like.size(3)})
                               .mode(torch::kBilinear)
                               .align_corners(true));
}

}  // namespace

ConvGRUImpl::ConvGRUImpl(int64_t hidden_dim, int64_t input_dim) {
  convz_ = register_module("convz", MakeConv(hidden_dim + input_dim, hidden_dim, 3));
  convr_ = register_module("convr", MakeConv(hidden_dim + input_dim, hidden_dim, 3));
  convq_ = register_module("convq", MakeConv(hidden_dim + input_dim, hidden_dim, 3));
}

torch::Tensor ConvGRUImpl::forward(const torch::Tensor& h,
                                   const GateContext& context,
                                   const std::vector<torch::Tensor>& inputs) {
  // [h, x] in what the convolutions read: under 16-bit autocast they would
  // cast an fp32 [h, x] to 16 bits, and do so twice (z and r, then q). The
  // same values, built once without the fp32 copy.
  const c10::ScalarType product = ProductDtype(h.device());
  std::vector<torch::Tensor> parts{h.to(product)};
  for (const torch::Tensor& input : inputs) parts.push_back(input.to(product));
  torch::Tensor hx = torch::cat(parts, 1);
  // z and r read the same input: one convolution with both kernels.
  const bool fused = zr_weight_.defined() && zr_versions_ == GateWeightVersions() &&
                     zr_weight_.device() == h.device() && zr_weight_.scalar_type() == product;
  const torch::Tensor zr =
      torch::conv2d(hx, fused ? zr_weight_ : torch::cat({convz_->weight, convr_->weight}),
                    fused ? zr_bias_ : torch::cat({convz_->bias, convr_->bias}), 1, 1)
          .add_(context.zr)
          .sigmoid_();
  const int64_t hidden = h.size(1);
  const torch::Tensor z = zr.narrow(1, 0, hidden);
  const torch::Tensor r = zr.narrow(1, hidden, hidden);
  // q reads [r * h, x]: the buffer of [h, x] with its h part overwritten
  // (r * h in h's dtype, then rounded once, as the cast of an fp32 [r * h, x]
  // would: a 16-bit output of the mixed product takes ATen's scalar path).
  torch::Tensor h_part = hx.narrow(1, 0, hidden);
  if (product == h.scalar_type()) {
    torch::mul_out(h_part, r, h);
  } else {
    h_part.copy_(r * h);
  }
  const torch::Tensor q = convq_->forward(hx).add_(context.q).tanh_();
  // (1 - z) * h + z * q as h + z * (q - h), summed in h's dtype. Under
  // 16-bit autocast q and z are 16-bit while the hidden state stays fp32:
  // q - h in fp32, then one fused pass (in-place on the 16-bit q took a
  // conversion copy per step). fp32 keeps the reference-exact sequence.
  if (q.scalar_type() != h.scalar_type()) return h.addcmul(q - h, z);
  return h + q.sub_(h).mul_(z);
}

int64_t ConvGRUImpl::GateWeightVersions() const {
  return convz_->weight._version() + convr_->weight._version() + convz_->bias._version() +
         convr_->bias._version();
}

void ConvGRUImpl::FuseGateWeights(c10::ScalarType dtype) {
  torch::NoGradGuard no_grad;
  // In the layout of the weights it stacks (BasicMultiUpdateBlock's are
  // channels-last).
  zr_weight_ = torch::cat({convz_->weight, convr_->weight})
                   .to(dtype)
                   .contiguous(convz_->weight.suggest_memory_format());
  zr_bias_ = torch::cat({convz_->bias, convr_->bias}).to(dtype);
  zr_versions_ = GateWeightVersions();
}

BasicMotionEncoderImpl::BasicMotionEncoderImpl(int64_t corr_planes,
                                               int64_t output_dim) {
  convc1_ = register_module("convc1", MakeConv(corr_planes, 64, 1));
  convc2_ = register_module("convc2", MakeConv(64, 64, 3));
  convf1_ = register_module("convf1", MakeConv(2, 64, 7));
  convf2_ = register_module("convf2", MakeConv(64, 64, 3));
  conv_ = register_module("_conv", MakeConv(64 + 64 + 64, output_dim - 2, 3));
}

torch::Tensor BasicMotionEncoderImpl::forward(const torch::Tensor& flow,
                                              const torch::Tensor& corr,
                                              const torch::Tensor& corr_mono) {
  // Both lookups share convc1 / convc2: one pass over them stacked in the batch.
  const auto encoded =
      convc2_->forward(convc1_->forward(torch::cat({corr, corr_mono}, 0)).relu_())
          .relu_()
          .chunk(2, 0);
  const torch::Tensor flo =
      convf2_->forward(convf1_->forward(flow).relu_()).relu_();
  const torch::Tensor out =
      conv_->forward(torch::cat({encoded[0], encoded[1], flo}, 1)).relu_();
  // In the convolutions' dtype, which only gru08 reads: the flow rounded as
  // its cast of an fp32 [out, flow] would. Cast first: a concatenation of
  // mixed dtypes takes a slower path.
  return torch::cat({out, flow.to(out.scalar_type())}, 1);
}

UpdateHeadImpl::UpdateHeadImpl(int64_t input_dim, int64_t hidden_dim,
                               int64_t output_dim) {
  conv1_ = register_module("conv1", MakeConv(input_dim, hidden_dim, 3));
  conv2_ = register_module("conv2", MakeConv(hidden_dim, output_dim, 3));
}

torch::Tensor UpdateHeadImpl::forward(const torch::Tensor& x) {
  return conv2_->forward(conv1_->forward(x).relu_());
}

BasicMultiUpdateBlockImpl::BasicMultiUpdateBlockImpl(int64_t corr_planes,
                                                     int64_t encoder_output_dim,
                                                     int64_t hidden_dim,
                                                     int64_t n_downsample) {
  encoder_ = register_module("encoder",
                             BasicMotionEncoder(corr_planes, encoder_output_dim));
  gru08_ = register_module("gru08",
                           ConvGRU(hidden_dim, encoder_output_dim + hidden_dim));
  gru16_ = register_module("gru16", ConvGRU(hidden_dim, 2 * hidden_dim));
  gru32_ = register_module("gru32", ConvGRU(hidden_dim, hidden_dim));
  flow_head_ = register_module("flow_head", UpdateHead(hidden_dim, 256, 2));
  const int64_t factor = int64_t{1} << n_downsample;
  mask_ = register_module(
      "mask", nn::Sequential(MakeConv(hidden_dim, 256, 3), nn::ReLU(),
                             MakeConv(256, factor * factor * 9, 1)));
}

torch::Tensor BasicMultiUpdateBlockImpl::forward(
    std::vector<torch::Tensor>& net, const std::vector<GateContext>& context,
    const torch::Tensor& corr, const torch::Tensor& corr_mono,
    const torch::Tensor& flow) {
  net[2] = gru32_->forward(net[2], context[2], {Pool2x(net[1])});
  net[1] = gru16_->forward(net[1], context[1],
                           {Pool2x(net[0]), ResizeLike(net[2], net[1])});
  const torch::Tensor motion = encoder_->forward(flow, corr, corr_mono);
  net[0] = gru08_->forward(net[0], context[0],
                           {motion, ResizeLike(net[1], net[0])});
  return flow_head_->forward(net[0]);
}

void BasicMultiUpdateBlockImpl::PrepareWeights(c10::ScalarType dtype) {
  torch::NoGradGuard no_grad;
  for (const std::shared_ptr<torch::nn::Module>& module : modules()) {
    if (auto* conv = module->as<torch::nn::Conv2d>()) {
      conv->weight.set_data(conv->weight.contiguous(torch::MemoryFormat::ChannelsLast));
    }
  }
  for (ConvGRUImpl* gru : {gru08_.get(), gru16_.get(), gru32_.get()}) {
    gru->FuseGateWeights(dtype);
  }
}

torch::Tensor BasicMultiUpdateBlockImpl::UpsampleMask(const torch::Tensor& net0) {
  return 0.25 * mask_->forward(net0);
}

}  // namespace depth::model
