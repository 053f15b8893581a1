#include "server/scheduling/process_limits.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <functional>
#include <optional>
#include <sstream>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/match.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"

namespace depth::server {
namespace {

std::optional<std::string> ReadFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) return std::nullopt;
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// A limit file's number; "max" (v2) and v1's near-2^63 "unlimited" count as
// no limit.
std::optional<int64_t> ReadLimit(const std::string& path) {
  const std::optional<std::string> text = ReadFile(path);
  if (!text) return std::nullopt;
  int64_t value = 0;
  if (!absl::SimpleAtoi(absl::StripAsciiWhitespace(*text), &value)) return std::nullopt;
  if (value <= 0 || value >= (int64_t{1} << 62)) return std::nullopt;
  return value;
}

std::optional<int64_t> MemTotal(const std::string& root) {
  const std::optional<std::string> text = ReadFile(root + "proc/meminfo");
  if (!text) return std::nullopt;
  for (absl::string_view line : absl::StrSplit(*text, '\n')) {
    if (!absl::ConsumePrefix(&line, "MemTotal:")) continue;
    line = absl::StripSuffix(absl::StripAsciiWhitespace(line), "kB");
    int64_t kib = 0;
    if (absl::SimpleAtoi(absl::StripAsciiWhitespace(line), &kib)) return kib * 1024;
  }
  return std::nullopt;
}

// The smallest of `limit_at(directory, v2)` over the process's cgroup of the
// v1 `controller` (or its v2 cgroup) and each parent up to the hierarchy's
// root: a parent's limit binds too.
std::optional<double> TightestCgroupLimit(
    const std::string& root, absl::string_view controller,
    const std::function<std::optional<double>(const std::string&, bool)>& limit_at) {
  const std::optional<std::string> membership = ReadFile(root + "proc/self/cgroup");
  if (!membership) return std::nullopt;
  std::optional<double> tightest;
  for (absl::string_view line : absl::StrSplit(*membership, '\n', absl::SkipEmpty())) {
    // "0::/path" (v2) or "N:memory:/path", "N:cpu,cpuacct:/path" (v1).
    const std::vector<std::string> fields = absl::StrSplit(line, absl::MaxSplits(':', 2));
    if (fields.size() != 3) continue;
    const bool v2 = fields[1].empty();
    const std::vector<absl::string_view> controllers = absl::StrSplit(fields[1], ',');
    if (!v2 && std::find(controllers.begin(), controllers.end(), controller) == controllers.end()) {
      continue;
    }
    const std::string base = root + "sys/fs/cgroup" + (v2 ? "" : "/" + fields[1]);
    std::string path = fields[2];
    while (true) {
      const std::optional<double> limit = limit_at(base + (path == "/" ? "" : path), v2);
      if (limit && (!tightest || *limit < *tightest)) tightest = limit;
      if (path.empty() || path == "/") break;
      path = path.substr(0, path.find_last_of('/'));
      if (path.empty()) path = "/";
    }
  }
  return tightest;
}

std::optional<double> MemoryLimitAt(const std::string& dir, bool v2) {
  const std::optional<int64_t> bytes =
      ReadLimit(dir + (v2 ? "/memory.max" : "/memory.limit_in_bytes"));
  return bytes ? std::optional<double>(double(*bytes)) : std::nullopt;
}

// CPUs as quota / period; "max" (v2) and -1 (v1) are no quota.
std::optional<double> CpuLimitAt(const std::string& dir, bool v2) {
  int64_t quota = 0, period = 0;
  if (v2) {
    const std::optional<std::string> text = ReadFile(dir + "/cpu.max");
    if (!text) return std::nullopt;
    const std::vector<absl::string_view> fields =
        absl::StrSplit(absl::StripAsciiWhitespace(*text), ' ', absl::SkipEmpty());
    if (fields.size() != 2 || !absl::SimpleAtoi(fields[0], &quota) ||
        !absl::SimpleAtoi(fields[1], &period)) {
      return std::nullopt;
    }
  } else {
    const std::optional<int64_t> q = ReadLimit(dir + "/cpu.cfs_quota_us");
    const std::optional<int64_t> p = ReadLimit(dir + "/cpu.cfs_period_us");
    if (!q || !p) return std::nullopt;
    quota = *q;
    period = *p;
  }
  if (quota <= 0 || period <= 0) return std::nullopt;
  return double(quota) / double(period);
}

}  // namespace

absl::StatusOr<int64_t> ProcessMemoryLimitBytes(const std::string& root_dir) {
  const std::string root = absl::StrCat(absl::StripSuffix(root_dir, "/"), "/");
  const std::optional<int64_t> total = MemTotal(root);
  if (!total) return absl::NotFoundError(absl::StrCat("cannot read MemTotal from ", root,
                                                      "proc/meminfo"));
  const std::optional<double> cgroup = TightestCgroupLimit(root, "memory", MemoryLimitAt);
  return cgroup ? std::min(*total, int64_t(*cgroup)) : *total;
}

int ProcessCpuLimit(int machine_cpus, const std::string& root_dir) {
  const std::string root = absl::StrCat(absl::StripSuffix(root_dir, "/"), "/");
  const std::optional<double> quota = TightestCgroupLimit(root, "cpu", CpuLimitAt);
  const int cpus = quota ? std::min(machine_cpus, int(std::ceil(*quota - 1e-9))) : machine_cpus;
  return std::max(1, cpus);
}

}  // namespace depth::server
