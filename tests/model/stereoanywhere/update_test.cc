#include "model/stereoanywhere/update.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include "model/precision.h"

namespace depth::model {
namespace {

struct GruInputs {
  torch::Tensor h;
  GateContext context;
  std::vector<torch::Tensor> inputs;
};

GruInputs RandomInputs() {
  torch::manual_seed(11);
  return {torch::randn({1, 8, 6, 10}), {torch::randn({1, 16, 6, 10}), torch::randn({1, 8, 6, 10})},
          {torch::randn({1, 4, 6, 10})}};
}

// The stacked gate weights give what concatenating them each call gives, at
// fp32 and under bf16 autocast, and a weight loaded after stacking is seen.
TEST(ConvGRUTest, FusedGateWeightsEqualConcatenatingThemEachCall) {
  torch::manual_seed(10);
  ConvGRU gru(8, 4);
  const GruInputs in = RandomInputs();
  torch::InferenceMode inference;
  const torch::Tensor unfused = gru->forward(in.h, in.context, in.inputs);
  gru->FuseGateWeights(torch::kFloat);
  EXPECT_TRUE(torch::equal(gru->forward(in.h, in.context, in.inputs), unfused));

  torch::Tensor bf16_unfused;
  {
    const AutocastScope autocast(Precision::kBFloat16, torch::kCPU);
    bf16_unfused = gru->forward(in.h, in.context, in.inputs);  // fp32 stack: not used
  }
  gru->FuseGateWeights(torch::kBFloat16);
  {
    const AutocastScope autocast(Precision::kBFloat16, torch::kCPU);
    EXPECT_TRUE(torch::equal(gru->forward(in.h, in.context, in.inputs), bf16_unfused));
  }
  // Outside autocast a bf16 stack does not fit: the fp32 weights are used.
  EXPECT_TRUE(torch::equal(gru->forward(in.h, in.context, in.inputs), unfused));

  gru->FuseGateWeights(torch::kFloat);
  {
    torch::NoGradGuard no_grad;
    for (auto& p : gru->named_parameters()) {
      if (p.key() == "convz.weight") p.value().mul_(2);
    }
  }
  const torch::Tensor reloaded = gru->forward(in.h, in.context, in.inputs);
  EXPECT_FALSE(torch::equal(reloaded, unfused));
  gru->FuseGateWeights(torch::kFloat);
  EXPECT_TRUE(torch::equal(gru->forward(in.h, in.context, in.inputs), reloaded));
}

}  // namespace
}  // namespace depth::model
