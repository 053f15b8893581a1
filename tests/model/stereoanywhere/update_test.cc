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

// Under bf16 autocast the step builds [h, x] and [r * h, x] in bf16 itself:
// the same values as autocast's casts of the fp32 concatenations before each
// convolution (the reference's sequence), bit for bit.
TEST(ConvGRUTest, Bf16StepEqualsAutocastOfTheFp32Concatenations) {
  torch::manual_seed(12);
  ConvGRU gru(8, 4);
  GruInputs in = RandomInputs();
  torch::InferenceMode inference;
  const AutocastScope autocast(Precision::kBFloat16, torch::kCPU);
  // In the model the context terms are bf16 convolution outputs.
  in.context = {in.context.zr.to(torch::kBFloat16), in.context.q.to(torch::kBFloat16)};
  const torch::Tensor& h = in.h;
  const torch::Tensor& x = in.inputs[0];
  const auto params = gru->named_parameters();
  const torch::Tensor zr =
      torch::conv2d(torch::cat({h, x}, 1),
                    torch::cat({params["convz.weight"], params["convr.weight"]}),
                    torch::cat({params["convz.bias"], params["convr.bias"]}), 1, 1)
          .add(in.context.zr)
          .sigmoid();
  const torch::Tensor z = zr.narrow(1, 0, 8), r = zr.narrow(1, 8, 8);
  ASSERT_EQ(z.scalar_type(), torch::kBFloat16);
  const torch::Tensor rh = r * h;
  ASSERT_EQ(rh.scalar_type(), torch::kFloat);
  const torch::Tensor q = torch::conv2d(torch::cat({rh, x}, 1), params["convq.weight"],
                                        params["convq.bias"], 1, 1)
                              .add(in.context.q)
                              .tanh();
  const torch::Tensor expected = h.addcmul(q - h, z);
  const torch::Tensor step = gru->forward(h, in.context, in.inputs);
  EXPECT_EQ(step.scalar_type(), torch::kFloat);
  EXPECT_TRUE(torch::equal(step, expected));
}

}  // namespace
}  // namespace depth::model
