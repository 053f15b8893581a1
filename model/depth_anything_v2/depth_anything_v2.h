// Depth Anything v2 (DINOv2 ViT encoder + DPT decoder): relative inverse depth
// from an ImageNet-normalised image whose sides are multiples of 14.
// Attribute names are the official ones ("pretrained", "depth_head"), so
// torch.save(model.state_dict()) files load 1:1.
#ifndef DEPTH_MODEL_DEPTH_ANYTHING_V2_DEPTH_ANYTHING_V2_H_
#define DEPTH_MODEL_DEPTH_ANYTHING_V2_DEPTH_ANYTHING_V2_H_

#include <cstdint>
#include <string>
#include <vector>

#include <torch/nn/module.h>
#include <torch/nn/pimpl.h>
#include <torch/types.h>

#include "model/checkpoint/checkpoint.h"
#include "model/depth_anything_v2/dinov2.h"
#include "model/depth_anything_v2/dpt_head.h"
#include "model/depth_anything_v2/mono_convention.h"

namespace depth::model {

struct DepthAnythingV2Config {
  std::string encoder;                  // "vits", "vitb" or "vitl"
  DinoV2Config backbone;
  std::vector<int64_t> intermediate_layers;  // blocks feeding the head
  DptHeadConfig head;
};

// The official configuration of an encoder; throws std::invalid_argument for
// anything but "vits", "vitb" and "vitl".
DepthAnythingV2Config DepthAnythingV2ConfigFor(const std::string& encoder);

// The encoder a state dict was saved from, told by its embedding width.
// Throws CheckpointError when the tensors are not a Depth Anything v2 model.
std::string InferDepthAnythingV2Encoder(const NamedTensors& state_dict);

class DepthAnythingV2Impl : public torch::nn::Module {
 public:
  explicit DepthAnythingV2Impl(const DepthAnythingV2Config& config);

  // B x 3 x H x W normalised image (H, W multiples of 14) -> B x H x W
  // non-negative relative inverse depth; the convention picks the DPT head's
  // last upsampling (mono_convention.h).
  torch::Tensor forward(const torch::Tensor& image,
                        MonoConvention convention = MonoConvention::kStereoAnywhere);

  const DepthAnythingV2Config& config() const { return config_; }

  // Converts the weights and biases of every matrix product and convolution
  // to `dtype` (bf16 or fp16) in place, once, for a network that only runs
  // under autocast to that type: autocast then casts nothing per forward, and
  // the weights take half the memory. Norms, layer scales, the class token and
  // position embeddings stay fp32. Idempotent for one dtype.
  void LowerProductWeights(c10::ScalarType dtype);
  // The dtype of the matrix products' weights: kFloat unless lowered.
  c10::ScalarType product_weight_dtype() const;

  DinoVisionTransformer pretrained{nullptr};
  DPTHead depth_head{nullptr};

 private:
  DepthAnythingV2Config config_;
};
TORCH_MODULE(DepthAnythingV2);

}  // namespace depth::model

#endif  // DEPTH_MODEL_DEPTH_ANYTHING_V2_DEPTH_ANYTHING_V2_H_
