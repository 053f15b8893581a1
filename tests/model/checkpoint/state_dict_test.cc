// LoadStateDict on a small module holding the layer kinds of the networks:
// convolutions with and without bias, batch norm (with its
// num_batches_tracked buffer) and a nested child.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <torch/torch.h>

#include "model/checkpoint/checkpoint.h"

namespace depth::model {
namespace {

using ::testing::HasSubstr;

struct HeadImpl : torch::nn::Module {
  HeadImpl()
      : conv(register_module("conv",
                             torch::nn::Conv2d(torch::nn::Conv2dOptions(4, 2, 1).bias(false)))) {}
  torch::nn::Conv2d conv;
};
TORCH_MODULE(Head);

struct NetImpl : torch::nn::Module {
  NetImpl()
      : conv(register_module("conv", torch::nn::Conv2d(3, 4, 3))),
        norm(register_module("norm", torch::nn::BatchNorm2d(4))),
        head(register_module("head", Head())) {}
  torch::nn::Conv2d conv;
  torch::nn::BatchNorm2d norm;
  Head head;
};
TORCH_MODULE(Net);

// A DataParallel-style state dict for Net: "module." keys, random values.
NamedTensors CheckpointFor(torch::ScalarType dtype = torch::kFloat) {
  Net source;
  NamedTensors tensors;
  for (const auto& item : source->named_parameters()) {
    tensors.emplace("module." + item.key(), torch::randn(item.value().sizes()).to(dtype));
  }
  for (const auto& item : source->named_buffers()) {
    tensors.emplace("module." + item.key(), item.value().clone());
  }
  tensors["module.norm.running_var"] = torch::rand({4}) + 0.5;
  tensors["module.norm.num_batches_tracked"] = torch::tensor(12, torch::kLong);
  return tensors;
}

std::string LoadError(Net& net, const NamedTensors& tensors,
                      const LoadStateDictOptions& options = {}) {
  try {
    LoadStateDict(*net, tensors, options);
  } catch (const CheckpointError& error) {
    return error.what();
  }
  return "";
}

TEST(StateDictTest, LoadsParametersAndBuffersByName) {
  const NamedTensors tensors = CheckpointFor();
  Net net;
  LoadStateDict(*net, tensors);
  EXPECT_TRUE(net->conv->weight.equal(tensors.at("module.conv.weight")));
  EXPECT_TRUE(net->conv->bias.equal(tensors.at("module.conv.bias")));
  EXPECT_TRUE(net->head->conv->weight.equal(tensors.at("module.head.conv.weight")));
  EXPECT_TRUE(net->norm->running_var.equal(tensors.at("module.norm.running_var")));
  EXPECT_EQ(net->norm->num_batches_tracked.item<std::int64_t>(), 12);
  // Loading copies: the module owns its tensors and still tracks gradients.
  EXPECT_NE(net->conv->weight.data_ptr(), tensors.at("module.conv.weight").data_ptr());
  EXPECT_TRUE(net->conv->weight.requires_grad());
}

TEST(StateDictTest, ConvertsDtypeToTheModules) {
  const NamedTensors tensors = CheckpointFor(torch::kHalf);
  Net net;
  LoadStateDict(*net, tensors);
  EXPECT_EQ(net->conv->weight.scalar_type(), torch::kFloat);
  EXPECT_TRUE(net->conv->weight.equal(tensors.at("module.conv.weight").to(torch::kFloat)));
}

TEST(StateDictTest, TakesKeysWithoutThePrefixAsTheyAre) {
  NamedTensors tensors;
  for (const auto& [key, tensor] : CheckpointFor()) tensors.emplace(key.substr(7), tensor);
  Net net;
  LoadStateDict(*net, tensors);
  EXPECT_TRUE(net->conv->bias.equal(tensors.at("conv.bias")));
}

TEST(StateDictTest, ReportsEveryProblemAtOnceAndLeavesTheModuleAlone) {
  NamedTensors tensors = CheckpointFor();
  tensors.erase("module.conv.bias");
  tensors.erase("module.norm.running_mean");
  tensors["module.extra.weight"] = torch::zeros({1});
  tensors["module.head.conv.weight"] = torch::zeros({2, 4, 3, 3});
  Net net;
  const torch::Tensor before = net->conv->weight.clone();

  const std::string error = LoadError(net, tensors);
  EXPECT_THAT(error, HasSubstr("missing keys (2): conv.bias, norm.running_mean"));
  EXPECT_THAT(error, HasSubstr("unexpected keys (1): extra.weight"));
  EXPECT_THAT(error, HasSubstr("shape mismatches (1): head.conv.weight (checkpoint [2, 4, 3, 3], "
                               "module [2, 4, 1, 1])"));
  EXPECT_TRUE(net->conv->weight.equal(before));
}

TEST(StateDictTest, AllowsUnexpectedKeysWhenAsked) {
  NamedTensors tensors = CheckpointFor();
  tensors["module.extra.weight"] = torch::zeros({1});
  Net net;
  EXPECT_NO_THROW(LoadStateDict(*net, tensors, {"module.", /*allow_unexpected=*/true}));
  tensors.erase("module.conv.weight");
  EXPECT_THAT(LoadError(net, tensors, {"module.", true}),
              HasSubstr("missing keys (1): conv.weight"));
}

TEST(StateDictTest, RejectsKeysThatCollideOnceStripped) {
  NamedTensors tensors = CheckpointFor();
  tensors["conv.weight"] = tensors.at("module.conv.weight");
  Net net;
  EXPECT_THAT(LoadError(net, tensors), HasSubstr("both name \"conv.weight\""));
}

}  // namespace
}  // namespace depth::model
