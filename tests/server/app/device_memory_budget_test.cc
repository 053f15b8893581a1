// The automatic memory budget on a CUDA device (issue 29): lowered to 80% of
// what the device has left for batches once the model is loaded and warm,
// with fake engines that report a device and its memory.
#include <gtest/gtest.h>

#include <memory>
#include <optional>
#include <utility>

#include "server/app/depth_server.h"
#include "tests/server/fake_engines.h"
#include "tests/server/test_engines.h"

namespace depth::server {
namespace {

constexpr int64_t kMiB = int64_t{1} << 20;

// A fake stereo engine on "cuda:0" whose device has `left` bytes for batches.
class DeviceStereoFactory final : public StereoEngineFactory {
 public:
  DeviceStereoFactory(testing::FakeEngineLog* log, std::optional<int64_t> left, bool cuda)
      : fake_(log, /*needs_mono=*/false), left_(left), cuda_(cuda) {}
  absl::StatusOr<std::unique_ptr<StereoEngine>> CreateInstance() override {
    return fake_.CreateInstance();
  }
  EngineIdentity Identity() const override { return fake_.Identity(); }
  ComputeDevice Device() const override {
    return cuda_ ? ComputeDevice::Cuda(0) : ComputeDevice::Cpu();
  }
  bool NeedsMono() const override { return false; }
  std::optional<int64_t> DeviceMemoryForBatches() const override { return left_; }

 private:
  testing::FakeStereoFactory fake_;
  std::optional<int64_t> left_;
  bool cuda_;
};

// A fake VFM whose device has `left` bytes for batches.
class DeviceMonoFactory final : public MonoEngineFactory {
 public:
  DeviceMonoFactory(testing::FakeEngineLog* log, int64_t left) : fake_(log), left_(left) {}
  absl::StatusOr<std::unique_ptr<MonoEngine>> CreateInstance() override {
    return fake_.CreateInstance();
  }
  EngineIdentity Identity() const override { return fake_.Identity(); }
  std::optional<int64_t> DeviceMemoryForBatches() const override { return left_; }

 private:
  testing::FakeMonoFactory fake_;
  int64_t left_;
};

struct DeviceSetup {
  std::optional<int64_t> stereo_left;
  bool stereo_on_cuda = true;
  std::optional<int64_t> vfm_left;
  int64_t max_memory_mb = kAutoMemoryBudget;
};

class DeviceMemoryBudgetTest : public ::testing::Test {
 protected:
  // The started server's budget in bytes, as ServerInfo reports it.
  int64_t BudgetOf(const DeviceSetup& setup) {
    DepthServerOptions options;
    options.host = "127.0.0.1";
    options.port = 0;
    options.metrics_port = 0;
    options.max_memory_mb = setup.max_memory_mb;
    options.build_engines = testing::BuildWith([this, setup](const EngineContext&) {
      PipelineEngines engines;
      engines.stereo =
          std::make_unique<DeviceStereoFactory>(&log_, setup.stereo_left, setup.stereo_on_cuda);
      if (setup.vfm_left) {
        engines.vfm = std::make_unique<DeviceMonoFactory>(&log_, *setup.vfm_left);
      }
      return engines;
    });
    absl::StatusOr<std::unique_ptr<DepthServer>> server = DepthServer::Start(std::move(options));
    EXPECT_TRUE(server.ok()) << server.status();
    if (!server.ok()) return -1;
    const int64_t budget = int64_t((*server)->info().memory_budget_bytes());
    (*server)->Shutdown(absl::Seconds(5));
    return budget;
  }

  testing::FakeEngineLog log_;
};

TEST_F(DeviceMemoryBudgetTest, TheAutomaticBudgetIsEightyPercentOfWhatTheDeviceHasLeft) {
  EXPECT_EQ(BudgetOf({.stereo_left = 1000 * kMiB}), 800 * kMiB);
}

TEST_F(DeviceMemoryBudgetTest, TheSmallerOfTheStereoAndVfmDevicesCounts) {
  EXPECT_EQ(BudgetOf({.stereo_left = 1000 * kMiB, .vfm_left = 500 * kMiB}), 400 * kMiB);
  // SGBM on the CPU, the VFM on a device.
  EXPECT_EQ(BudgetOf({.stereo_left = std::nullopt, .stereo_on_cuda = false,
                      .vfm_left = 500 * kMiB}),
            400 * kMiB);
}

TEST_F(DeviceMemoryBudgetTest, ADeviceWithMoreThanTheHostLeavesTheHostBudget) {
  const int64_t host = BudgetOf({.stereo_left = std::nullopt, .stereo_on_cuda = false});
  ASSERT_GT(host, 0);
  EXPECT_EQ(BudgetOf({.stereo_left = 100 * host}), host);
}

TEST_F(DeviceMemoryBudgetTest, AnExplicitBudgetIsKept) {
  EXPECT_EQ(BudgetOf({.stereo_left = 100 * kMiB, .max_memory_mb = 3000}), 3000 * kMiB);
  // 0 keeps admission off.
  EXPECT_EQ(BudgetOf({.stereo_left = 100 * kMiB, .max_memory_mb = 0}), 0);
}

}  // namespace
}  // namespace depth::server
