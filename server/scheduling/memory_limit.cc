#include "server/scheduling/memory_limit.h"

#include <algorithm>
#include <fstream>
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

// The cgroup limits on the way from the process's own cgroup up to the
// hierarchy's root, tightest first found (a parent's limit binds too).
std::optional<int64_t> CgroupLimit(const std::string& root) {
  const std::optional<std::string> membership = ReadFile(root + "proc/self/cgroup");
  if (!membership) return std::nullopt;
  std::optional<int64_t> tightest;
  const auto consider = [&tightest](std::optional<int64_t> limit) {
    if (limit && (!tightest || *limit < *tightest)) tightest = limit;
  };
  for (absl::string_view line : absl::StrSplit(*membership, '\n', absl::SkipEmpty())) {
    // "0::/path" (v2) or "N:memory:/path" (v1).
    const std::vector<std::string> fields = absl::StrSplit(line, absl::MaxSplits(':', 2));
    if (fields.size() != 3) continue;
    const bool v2 = fields[1].empty();
    const bool v1_memory = absl::StrContains(absl::StrCat(",", fields[1], ","), ",memory,");
    if (!v2 && !v1_memory) continue;
    const std::string base = root + (v2 ? "sys/fs/cgroup" : "sys/fs/cgroup/memory");
    const char* file = v2 ? "/memory.max" : "/memory.limit_in_bytes";
    std::string path = fields[2];
    while (true) {
      consider(ReadLimit(base + (path == "/" ? "" : path) + file));
      if (path.empty() || path == "/") break;
      path = path.substr(0, path.find_last_of('/'));
      if (path.empty()) path = "/";
    }
  }
  return tightest;
}

}  // namespace

absl::StatusOr<int64_t> ProcessMemoryLimitBytes(const std::string& root_dir) {
  const std::string root = absl::StrCat(absl::StripSuffix(root_dir, "/"), "/");
  const std::optional<int64_t> total = MemTotal(root);
  if (!total) return absl::NotFoundError(absl::StrCat("cannot read MemTotal from ", root,
                                                      "proc/meminfo"));
  const std::optional<int64_t> cgroup = CgroupLimit(root);
  return cgroup ? std::min(*total, *cgroup) : *total;
}

}  // namespace depth::server
