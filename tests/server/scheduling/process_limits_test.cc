#include "server/scheduling/process_limits.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include <unistd.h>

namespace depth::server {
namespace {

namespace fs = std::filesystem;

// A fake root with /proc and /sys/fs/cgroup files.
class FakeRoot {
 public:
  FakeRoot() : root_(fs::temp_directory_path() / ("process_limits_test_" + std::to_string(getpid()) +
                                                  "_" + std::to_string(counter_++))) {
    fs::create_directories(root_);
    Write("proc/meminfo", "MemTotal:       16384000 kB\nMemFree:         1000 kB\n");
  }
  ~FakeRoot() { fs::remove_all(root_); }
  void Write(const std::string& path, const std::string& text) {
    fs::create_directories((root_ / path).parent_path());
    std::ofstream(root_ / path) << text;
  }
  std::string path() const { return root_.string(); }

 private:
  static inline int counter_ = 0;
  fs::path root_;
};

TEST(MemoryLimitTest, MemTotalWithoutACgroupLimit) {
  FakeRoot root;
  root.Write("proc/self/cgroup", "0::/user.slice/session.scope\n");
  root.Write("sys/fs/cgroup/user.slice/session.scope/memory.max", "max\n");
  EXPECT_EQ(*ProcessMemoryLimitBytes(root.path()), 16384000ll * 1024);
}

TEST(MemoryLimitTest, TheTightestCgroupV2LimitOnThePathBinds) {
  FakeRoot root;
  root.Write("proc/self/cgroup", "0::/a/b\n");
  root.Write("sys/fs/cgroup/a/b/memory.max", "8000000000\n");
  root.Write("sys/fs/cgroup/a/memory.max", "3000000000\n");
  EXPECT_EQ(*ProcessMemoryLimitBytes(root.path()), 3000000000ll);
}

TEST(MemoryLimitTest, CgroupV1MemoryControllerLimit) {
  FakeRoot root;
  root.Write("proc/self/cgroup", "4:cpu,cpuacct:/x\n3:memory:/docker/abc\n");
  root.Write("sys/fs/cgroup/memory/docker/abc/memory.limit_in_bytes", "2147483648\n");
  // v1's "unlimited" is a number near 2^63.
  root.Write("sys/fs/cgroup/memory/memory.limit_in_bytes", "9223372036854771712\n");
  EXPECT_EQ(*ProcessMemoryLimitBytes(root.path()), 2147483648ll);
}

TEST(MemoryLimitTest, ALimitAboveMemTotalLeavesMemTotal) {
  FakeRoot root;
  root.Write("proc/self/cgroup", "0::/\n");
  root.Write("sys/fs/cgroup/memory.max", "999999999999\n");
  EXPECT_EQ(*ProcessMemoryLimitBytes(root.path()), 16384000ll * 1024);
}

TEST(MemoryLimitTest, NoMeminfoIsNotFound) {
  EXPECT_EQ(ProcessMemoryLimitBytes("/nonexistent-root").status().code(),
            absl::StatusCode::kNotFound);
}

TEST(MemoryLimitTest, ThisMachineHasALimit) {
  const absl::StatusOr<int64_t> limit = ProcessMemoryLimitBytes();
  ASSERT_TRUE(limit.ok()) << limit.status();
  EXPECT_GT(*limit, int64_t{1} << 28);
}

TEST(CpuLimitTest, TheMachinesCpusWithoutAQuota) {
  FakeRoot root;
  root.Write("proc/self/cgroup", "0::/user.slice\n");
  root.Write("sys/fs/cgroup/user.slice/cpu.max", "max 100000\n");
  EXPECT_EQ(ProcessCpuLimit(16, root.path()), 16);
  EXPECT_EQ(ProcessCpuLimit(16, "/no/such/root"), 16);
}

TEST(CpuLimitTest, ACgroupV2QuotaRoundsUpAndTheTightestBinds) {
  FakeRoot root;
  root.Write("proc/self/cgroup", "0::/kubepods/pod1/c1\n");
  root.Write("sys/fs/cgroup/kubepods/pod1/c1/cpu.max", "250000 100000\n");  // 2.5 CPUs
  EXPECT_EQ(ProcessCpuLimit(16, root.path()), 3);
  root.Write("sys/fs/cgroup/kubepods/pod1/cpu.max", "150000 100000\n");
  EXPECT_EQ(ProcessCpuLimit(16, root.path()), 2);
  // Never more than the machine has, never less than one.
  EXPECT_EQ(ProcessCpuLimit(1, root.path()), 1);
  root.Write("sys/fs/cgroup/kubepods/cpu.max", "10000 100000\n");
  EXPECT_EQ(ProcessCpuLimit(16, root.path()), 1);
}

TEST(CpuLimitTest, CgroupV1CfsQuota) {
  FakeRoot root;
  root.Write("proc/self/cgroup", "5:memory:/docker/abc\n4:cpu,cpuacct:/docker/abc\n");
  root.Write("sys/fs/cgroup/cpu,cpuacct/docker/abc/cpu.cfs_quota_us", "400000\n");
  root.Write("sys/fs/cgroup/cpu,cpuacct/docker/abc/cpu.cfs_period_us", "100000\n");
  root.Write("sys/fs/cgroup/cpu,cpuacct/cpu.cfs_quota_us", "-1\n");  // the root: none
  root.Write("sys/fs/cgroup/cpu,cpuacct/cpu.cfs_period_us", "100000\n");
  EXPECT_EQ(ProcessCpuLimit(16, root.path()), 4);
}

}  // namespace
}  // namespace depth::server
