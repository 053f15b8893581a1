#include "model/device_constants.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <string>

#include "model/depth_anything_v2/opencv_cubic_resize.h"

namespace depth::model {
namespace {

TEST(DeviceConstantTest, TheCubicResizeMakesItsTapsOncePerSize) {
  const torch::Tensor image = torch::rand({1, 3, 20, 30});
  const size_t before = DeviceConstantCount();
  const torch::Tensor first = ResizeCubicLikeOpenCv(image, 28, 42);
  const size_t kept = DeviceConstantCount();
  EXPECT_EQ(kept, before + 4);  // index and weight of both axes
  EXPECT_TRUE(torch::equal(ResizeCubicLikeOpenCv(image, 28, 42), first));
  EXPECT_EQ(DeviceConstantCount(), kept);
}

TEST(DeviceConstantTest, IsMadeOncePerKeyAndDeviceAndKeptWithinTheBound) {
  int made = 0;
  const auto make = [&] {
    ++made;
    return torch::arange(4, torch::kFloat);
  };
  const torch::Tensor a = DeviceConstant("test:a", torch::kCPU, make);
  const torch::Tensor again = DeviceConstant("test:a", torch::kCPU, make);
  EXPECT_EQ(made, 1);
  EXPECT_EQ(a.data_ptr(), again.data_ptr());
  EXPECT_TRUE(torch::equal(a, torch::arange(4, torch::kFloat)));
  const torch::Tensor b = DeviceConstant("test:b", torch::kCPU, make);
  EXPECT_EQ(made, 2);
  EXPECT_NE(a.data_ptr(), b.data_ptr());

  // Past the bound (this test runs last: it fills the store) they are made
  // per call, and nothing kept is dropped.
  for (size_t i = DeviceConstantCount(); i < kMaxDeviceConstants; ++i) {
    DeviceConstant("test:fill" + std::to_string(i), torch::kCPU, make);
  }
  EXPECT_EQ(DeviceConstantCount(), kMaxDeviceConstants);
  made = 0;
  DeviceConstant("test:beyond", torch::kCPU, make);
  DeviceConstant("test:beyond", torch::kCPU, make);
  EXPECT_EQ(made, 2);
  EXPECT_EQ(DeviceConstantCount(), kMaxDeviceConstants);
  EXPECT_EQ(DeviceConstant("test:a", torch::kCPU, make).data_ptr(), a.data_ptr());
}

}  // namespace
}  // namespace depth::model
