#include "model/precision.h"

#include <ATen/Context.h>
#include <ATen/autocast_mode.h>
#include <gtest/gtest.h>
#include <torch/torch.h>

namespace depth::model {
namespace {

TEST(PrecisionTest, ParsesFlagValuesAndNamesThem) {
  for (const Precision p : {Precision::kFloat32, Precision::kBFloat16, Precision::kFloat16}) {
    EXPECT_EQ(ParsePrecision(PrecisionName(p)), p);
  }
  EXPECT_EQ(ComputeDtype(Precision::kFloat32), torch::kFloat);
  EXPECT_EQ(ComputeDtype(Precision::kBFloat16), torch::kBFloat16);
  EXPECT_EQ(ComputeDtype(Precision::kFloat16), torch::kHalf);
  EXPECT_EQ(ComputeDtypeName(Precision::kFloat32), "float32");
  EXPECT_EQ(ComputeDtypeName(Precision::kBFloat16), "bfloat16");
  EXPECT_EQ(ComputeDtypeName(Precision::kFloat16), "float16");
  EXPECT_THROW(ParsePrecision("BF16"), PrecisionError);
  EXPECT_THROW(ParsePrecision("fp64"), PrecisionError);
}

TEST(PrecisionTest, Fp16NeedsCuda) {
  EXPECT_THROW(CheckPrecisionSupported(Precision::kFloat16, torch::kCPU), PrecisionError);
  EXPECT_THROW(AutocastScope(Precision::kFloat16, torch::kCPU), PrecisionError);
  EXPECT_NO_THROW(CheckPrecisionSupported(Precision::kFloat16, torch::Device(torch::kCUDA)));
  EXPECT_NO_THROW(CheckPrecisionSupported(Precision::kBFloat16, torch::kCPU));
}

// TF32 would put fp32 convolutions on a GPU 1e-3 off the reference.
TEST(PrecisionTest, Fp32TurnsTf32OffAnd16BitPrecisionsLeaveIt) {
  at::globalContext().setAllowTF32CuDNN(true);
  at::globalContext().setAllowTF32CuBLAS(true);
  { const AutocastScope bf16(Precision::kBFloat16, torch::kCPU); }
  EXPECT_TRUE(at::globalContext().allowTF32CuDNN());
  EXPECT_TRUE(at::globalContext().allowTF32CuBLAS());
  { const AutocastScope fp32(Precision::kFloat32, torch::kCPU); }
  EXPECT_FALSE(at::globalContext().allowTF32CuDNN());
  EXPECT_FALSE(at::globalContext().allowTF32CuBLAS());
}

TEST(PrecisionTest, Bf16ScopeConvolvesIn16BitsAndRestoresTheThreadState) {
  torch::InferenceMode inference;
  const torch::Tensor x = torch::randn({1, 8, 6, 6});
  const torch::Tensor w = torch::randn({4, 8, 3, 3});
  ASSERT_FALSE(at::autocast::is_cpu_enabled());
  {
    const AutocastScope bf16(Precision::kBFloat16, torch::kCPU);
    EXPECT_EQ(torch::conv2d(x, w).scalar_type(), torch::kBFloat16);
    {
      // A nested fp32 scope is exact again, and leaves the outer one on.
      const AutocastScope fp32(Precision::kFloat32, torch::kCPU);
      EXPECT_EQ(torch::conv2d(x, w).scalar_type(), torch::kFloat);
    }
    EXPECT_TRUE(at::autocast::is_cpu_enabled());
    EXPECT_EQ(torch::conv2d(x, w).scalar_type(), torch::kBFloat16);
  }
  EXPECT_FALSE(at::autocast::is_cpu_enabled());
  EXPECT_EQ(torch::conv2d(x, w).scalar_type(), torch::kFloat);
}

}  // namespace
}  // namespace depth::model
