// How much memory this process may use: the tightest of its cgroup's limit
// (v2 memory.max, or v1 memory.limit_in_bytes) and the machine's MemTotal.
// The default memory budget (--max_memory_mb) is a fraction of it. Reads
// files under `root` ("/" in production; tests pass a fake tree).
#ifndef DEPTH_SERVER_SCHEDULING_MEMORY_LIMIT_H_
#define DEPTH_SERVER_SCHEDULING_MEMORY_LIMIT_H_

#include <cstdint>
#include <string>

#include "absl/status/statusor.h"

namespace depth::server {

// NOT_FOUND when not even /proc/meminfo can be read.
absl::StatusOr<int64_t> ProcessMemoryLimitBytes(const std::string& root = "/");

}  // namespace depth::server

#endif  // DEPTH_SERVER_SCHEDULING_MEMORY_LIMIT_H_
