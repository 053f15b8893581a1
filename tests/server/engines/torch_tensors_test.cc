// The typed compute options mapped onto LibTorch: what this build and
// machine can run is accepted, the rest refused naming the flag. Maps come
// back from tensors intact.
#include "server/engines/torch_tensors.h"

#include <gtest/gtest.h>
#include <torch/cuda.h>
#include <torch/torch.h>

#include <string>

namespace depth::server {
namespace {

TEST(TorchDeviceForTest, TheCpuIsAlwaysThere) {
  const absl::StatusOr<torch::Device> device = TorchDeviceFor(ComputeDevice::Cpu());
  ASSERT_TRUE(device.ok()) << device.status();
  EXPECT_EQ(device->str(), "cpu");
}

TEST(TorchDeviceForTest, CudaIsRefusedWhereThereIsNone) {
  if (torch::cuda::is_available()) GTEST_SKIP() << "this machine has a CUDA device";
  for (const ComputeDevice& cuda : {ComputeDevice::Cuda(), ComputeDevice::Cuda(1)}) {
    const absl::StatusOr<torch::Device> device = TorchDeviceFor(cuda);
    EXPECT_EQ(device.status().code(), absl::StatusCode::kFailedPrecondition);
    EXPECT_EQ(std::string(device.status().message()),
              "--device=" + ComputeDeviceName(cuda) + ": this LibTorch build sees no CUDA device");
  }
}

TEST(TorchDeviceForTest, CudaDevicesOfThisMachineMapToTheirOrdinals) {
  if (!torch::cuda::is_available()) GTEST_SKIP() << "no CUDA device";
  const int count = int(torch::cuda::device_count());
  const absl::StatusOr<torch::Device> current = TorchDeviceFor(ComputeDevice::Cuda());
  ASSERT_TRUE(current.ok()) << current.status();
  EXPECT_EQ(current->str(), "cuda");
  const absl::StatusOr<torch::Device> last = TorchDeviceFor(ComputeDevice::Cuda(count - 1));
  ASSERT_TRUE(last.ok()) << last.status();
  EXPECT_EQ(last->str(), "cuda:" + std::to_string(count - 1));
  const absl::StatusOr<torch::Device> beyond = TorchDeviceFor(ComputeDevice::Cuda(count));
  EXPECT_EQ(beyond.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(beyond.status().message().find("--device=cuda:" + std::to_string(count)),
            std::string::npos)
      << beyond.status();
}

TEST(TorchDeviceForTest, NegativeOrdinalsBesidesTheCurrentDeviceAreRefused) {
  const absl::StatusOr<torch::Device> device = TorchDeviceFor(ComputeDevice::Cuda(-2));
  EXPECT_EQ(device.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(device.status().message().find("--device"), std::string::npos) << device.status();
}

TEST(CheckPrecisionRunsTest, EachPrecisionRunsWhereItCan) {
  struct Case {
    model::Precision precision;
    torch::Device device;
  };
  // Constructing a CUDA device object needs no CUDA.
  const Case cases[] = {
      {model::Precision::kFloat32, torch::kCPU},
      {model::Precision::kBFloat16, torch::kCPU},
      {model::Precision::kFloat16, torch::Device(torch::kCUDA)},
  };
  for (const Case& c : cases) {
    const absl::Status runs = CheckPrecisionRuns(c.precision, c.device);
    EXPECT_TRUE(runs.ok()) << model::PrecisionName(c.precision) << ": " << runs;
  }
}

TEST(CheckPrecisionRunsTest, Fp16OffCudaIsRefusedNamingTheFlag) {
  const absl::Status runs = CheckPrecisionRuns(model::Precision::kFloat16, torch::kCPU);
  EXPECT_EQ(runs.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(runs.message().rfind("--precision: ", 0), 0u) << runs;
  EXPECT_NE(runs.message().find("CUDA"), std::string::npos) << runs;
}

TEST(TensorsToMapsTest, EveryRowOfEveryTensorComesBackAsItsMap) {
  torch::manual_seed(3);
  // Sizes, ranks and float types that differ, as an engine's outputs do.
  const torch::Tensor full = torch::rand({2, 1, 5, 7});
  const torch::Tensor low = torch::rand({2, 1, 2, 3}).to(torch::kBFloat16);
  const torch::Tensor raw = torch::rand({2, 4, 6});
  const std::vector<std::vector<cv::Mat>> maps = TensorsToMaps({full, low, raw});
  ASSERT_EQ(maps.size(), 3u);
  const torch::Tensor* tensors[] = {&full, &low, &raw};
  for (size_t t = 0; t < 3; ++t) {
    ASSERT_EQ(maps[t].size(), 2u) << t;
    const torch::Tensor expected = tensors[t]->to(torch::kFloat32).reshape({2, -1});
    for (int64_t b = 0; b < 2; ++b) {
      const cv::Mat& map = maps[t][size_t(b)];
      ASSERT_EQ(map.type(), CV_32F);
      ASSERT_EQ(map.rows, int(tensors[t]->size(-2))) << t;
      ASSERT_EQ(map.cols, int(tensors[t]->size(-1))) << t;
      for (int i = 0; i < int(map.total()); ++i) {
        EXPECT_EQ(map.at<float>(i / map.cols, i % map.cols), expected[b][i].item<float>())
            << t << " " << b << " " << i;
      }
    }
  }
}

}  // namespace
}  // namespace depth::server
