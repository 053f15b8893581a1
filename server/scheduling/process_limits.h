// What this process may use of the machine, as its cgroups (a container's
// limits) say: memory, of which the default memory budget (--max_memory_mb)
// is a fraction, and CPUs, from which the compute threads are sized
// (hardware_concurrency ignores a container's CPU quota). Each is the
// tightest limit on the way from the process's cgroup up to the root, v2 or
// v1. Reads files under `root` ("/" in production; tests pass a fake tree).
#ifndef DEPTH_SERVER_SCHEDULING_PROCESS_LIMITS_H_
#define DEPTH_SERVER_SCHEDULING_PROCESS_LIMITS_H_

#include <cstdint>
#include <string>

#include "absl/status/statusor.h"

namespace depth::server {

// The tightest of the cgroup memory limits (v2 memory.max, v1
// memory.limit_in_bytes) and MemTotal; NOT_FOUND when not even
// /proc/meminfo can be read.
absl::StatusOr<int64_t> ProcessMemoryLimitBytes(const std::string& root = "/");

// The CPUs the process may keep busy: the tightest cgroup quota (v2 cpu.max
// "QUOTA PERIOD", v1 cpu.cfs_quota_us / cpu.cfs_period_us) rounded up, at
// most `machine_cpus`; `machine_cpus` without a quota. At least 1.
int ProcessCpuLimit(int machine_cpus, const std::string& root = "/");

}  // namespace depth::server

#endif  // DEPTH_SERVER_SCHEDULING_PROCESS_LIMITS_H_
