#include "model/depth_anything_v2/depth_anything_v2.h"

#include <stdexcept>

#include <torch/nn/functional/activation.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/modules/linear.h>

namespace depth::model {

DepthAnythingV2Config DepthAnythingV2ConfigFor(const std::string& encoder) {
  if (encoder == "vits") {
    return {encoder, {384, 12, 6}, {2, 5, 8, 11}, {384, 64, {48, 96, 192, 384}}};
  }
  if (encoder == "vitb") {
    return {encoder, {768, 12, 12}, {2, 5, 8, 11}, {768, 128, {96, 192, 384, 768}}};
  }
  if (encoder == "vitl") {
    return {encoder,
            {1024, 24, 16},
            {4, 11, 17, 23},
            {1024, 256, {256, 512, 1024, 1024}}};
  }
  throw std::invalid_argument("unsupported Depth Anything v2 encoder '" + encoder +
                              "' (expected vits, vitb or vitl)");
}

std::string InferDepthAnythingV2Encoder(const NamedTensors& state_dict) {
  const auto cls_token = state_dict.find("pretrained.cls_token");
  if (cls_token == state_dict.end() || cls_token->second.dim() != 3) {
    throw CheckpointError(
        "not a Depth Anything v2 state dict: no 3-d 'pretrained.cls_token'");
  }
  switch (cls_token->second.size(2)) {
    case 384:
      return "vits";
    case 768:
      return "vitb";
    case 1024:
      return "vitl";
    default:
      throw CheckpointError("unsupported Depth Anything v2 embedding width " +
                            std::to_string(cls_token->second.size(2)) +
                            " (vits 384, vitb 768, vitl 1024)");
  }
}

DepthAnythingV2Impl::DepthAnythingV2Impl(const DepthAnythingV2Config& config)
    : pretrained(register_module("pretrained", DinoVisionTransformer(config.backbone))),
      depth_head(register_module("depth_head", DPTHead(config.head))),
      config_(config) {}

torch::Tensor DepthAnythingV2Impl::forward(const torch::Tensor& image,
                                           MonoConvention convention) {
  // The backbone validates the shape first.
  const std::vector<torch::Tensor> tokens =
      pretrained->GetIntermediateLayers(image, config_.intermediate_layers);
  const int64_t grid_h = image.size(2) / DinoVisionTransformerImpl::kPatchSize;
  const int64_t grid_w = image.size(3) / DinoVisionTransformerImpl::kPatchSize;
  return depth_head
      ->forward(tokens, grid_h, grid_w,
                /*output_align_corners=*/convention == MonoConvention::kUpstream)
      .relu_()
      .squeeze(1);
}

void DepthAnythingV2Impl::LowerProductWeights(c10::ScalarType dtype) {
  torch::NoGradGuard no_grad;
  for (const std::shared_ptr<torch::nn::Module>& module : modules()) {
    const bool product = module->as<torch::nn::Linear>() != nullptr ||
                         module->as<torch::nn::Conv2d>() != nullptr ||
                         module->as<torch::nn::ConvTranspose2d>() != nullptr;
    if (!product) continue;
    for (torch::Tensor& parameter : module->parameters(/*recurse=*/false)) {
      parameter.set_data(parameter.to(dtype));
    }
  }
}

c10::ScalarType DepthAnythingV2Impl::product_weight_dtype() const {
  return pretrained->blocks->at<BlockImpl>(0).attn->qkv->weight.scalar_type();
}

}  // namespace depth::model
