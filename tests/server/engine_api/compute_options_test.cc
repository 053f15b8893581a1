// The typed compute options' text forms: parse/print round trips, the errors
// for bad values, and the Abseil flag hooks depth_server's flags use.
#include "server/engine_api/compute_options.h"

#include <gtest/gtest.h>

#include <string>

#include "absl/flags/marshalling.h"

namespace depth::server {
namespace {

TEST(ComputeOptionsTest, DefaultsAreTheCpuAtFloat32) {
  const ComputeOptions options;
  EXPECT_EQ(options.device, ComputeDevice::Cpu());
  EXPECT_FALSE(options.device.is_cuda());
  EXPECT_EQ(options.precision, model::Precision::kFloat32);
}

TEST(ComputeOptionsTest, DeviceTextRoundTrips) {
  for (const char* text : {"cpu", "cuda", "cuda:0", "cuda:1", "cuda:15"}) {
    const absl::StatusOr<ComputeDevice> device = ParseComputeDevice(text);
    ASSERT_TRUE(device.ok()) << text << ": " << device.status();
    EXPECT_EQ(ComputeDeviceName(*device), text);
  }
  EXPECT_EQ(*ParseComputeDevice("cpu"), ComputeDevice::Cpu());
  EXPECT_EQ(*ParseComputeDevice("cuda"), ComputeDevice::Cuda());
  EXPECT_EQ(ParseComputeDevice("cuda")->cuda_ordinal, ComputeDevice::kCurrentCuda);
  EXPECT_EQ(*ParseComputeDevice("cuda:3"), ComputeDevice::Cuda(3));
  EXPECT_NE(ComputeDevice::Cuda(0), ComputeDevice::Cuda());
  EXPECT_NE(ComputeDevice::Cuda(), ComputeDevice::Cpu());
}

TEST(ComputeOptionsTest, BadDevicesNameTheFlagAndTheAcceptedValues) {
  for (const char* text : {"", "CPU", "gpu", "mps", "cpu:0", "cuda:", "cuda:-1", "cuda:+1",
                           "cuda: 1", "cuda:01", "cuda:1x", "cuda:99999999999", " cuda"}) {
    const absl::StatusOr<ComputeDevice> device = ParseComputeDevice(text);
    ASSERT_FALSE(device.ok()) << "'" << text << "'";
    EXPECT_EQ(device.status().code(), absl::StatusCode::kInvalidArgument) << text;
    const std::string message(device.status().message());
    EXPECT_EQ(message.rfind("--device: '" + std::string(text) + "'", 0), 0u) << message;
    EXPECT_NE(message.find("cpu, cuda or cuda:N"), std::string::npos) << message;
  }
}

TEST(ComputeOptionsTest, PrecisionTextRoundTrips) {
  for (model::Precision precision :
       {model::Precision::kFloat32, model::Precision::kBFloat16, model::Precision::kFloat16}) {
    const absl::StatusOr<model::Precision> parsed =
        ParseComputePrecision(model::PrecisionName(precision));
    ASSERT_TRUE(parsed.ok()) << parsed.status();
    EXPECT_EQ(*parsed, precision);
  }
  EXPECT_EQ(model::PrecisionName(model::Precision::kFloat32), "fp32");
  EXPECT_EQ(model::PrecisionName(model::Precision::kBFloat16), "bf16");
  EXPECT_EQ(model::PrecisionName(model::Precision::kFloat16), "fp16");
}

TEST(ComputeOptionsTest, BadPrecisionsNameTheFlagAndTheAcceptedValues) {
  for (const char* text : {"fp64", "", "BF16", "float32", "fp32 "}) {
    const absl::StatusOr<model::Precision> precision = ParseComputePrecision(text);
    ASSERT_FALSE(precision.ok()) << "'" << text << "'";
    EXPECT_EQ(precision.status().code(), absl::StatusCode::kInvalidArgument) << text;
    const std::string message(precision.status().message());
    EXPECT_EQ(message.rfind("--precision: ", 0), 0u) << message;
    EXPECT_NE(message.find("'" + std::string(text) + "'"), std::string::npos) << message;
    EXPECT_NE(message.find("fp32, bf16 or fp16"), std::string::npos) << message;
  }
}

// absl::ParseFlag / UnparseFlag reach the types' hooks as ABSL_FLAG does.
TEST(ComputeOptionsTest, AbseilFlagHooksParseAndPrintTheSameText) {
  ComputeDevice device;
  std::string error;
  ASSERT_TRUE(absl::ParseFlag("cuda:2", &device, &error)) << error;
  EXPECT_EQ(device, ComputeDevice::Cuda(2));
  EXPECT_EQ(absl::UnparseFlag(device), "cuda:2");
  EXPECT_FALSE(absl::ParseFlag("tpu", &device, &error));
  EXPECT_EQ(error, "--device: 'tpu' is not cpu, cuda or cuda:N (N = 0, 1, ...)");
  EXPECT_EQ(device, ComputeDevice::Cuda(2)) << "a refused value leaves the flag as it was";

  model::Precision precision = model::Precision::kFloat32;
  ASSERT_TRUE(absl::ParseFlag("bf16", &precision, &error)) << error;
  EXPECT_EQ(precision, model::Precision::kBFloat16);
  EXPECT_EQ(absl::UnparseFlag(precision), "bf16");
  EXPECT_FALSE(absl::ParseFlag("fp8", &precision, &error));
  EXPECT_EQ(error, "--precision: unknown precision 'fp8' (expected fp32, bf16 or fp16)");
  EXPECT_EQ(precision, model::Precision::kBFloat16);
}

}  // namespace
}  // namespace depth::server
