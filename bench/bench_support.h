// What the benchmarks share: `--name=value` arguments and the process's
// resident-size readings from /proc/self. Header-only; bench/ links no
// library of its own.
#ifndef DEPTH_BENCH_BENCH_SUPPORT_H_
#define DEPTH_BENCH_BENCH_SUPPORT_H_

#include <fstream>
#include <map>
#include <stdexcept>
#include <string>

namespace depth::bench {

// Every argument must be `--name=value` (std::invalid_argument otherwise).
class Flags {
 public:
  Flags(int argc, char** argv) {
    for (int i = 1; i < argc; ++i) {
      const std::string arg = argv[i];
      const size_t eq = arg.find('=');
      if (arg.rfind("--", 0) != 0 || eq == std::string::npos) {
        throw std::invalid_argument("expected --name=value, got " + arg);
      }
      values_[arg.substr(2, eq - 2)] = arg.substr(eq + 1);
    }
  }

  std::string String(const std::string& name, const std::string& fallback) const {
    const auto it = values_.find(name);
    return it == values_.end() ? fallback : it->second;
  }
  int Int(const std::string& name, int fallback) const {
    const auto it = values_.find(name);
    return it == values_.end() ? fallback : std::stoi(it->second);
  }

 private:
  std::map<std::string, std::string> values_;
};

// A field of /proc/self/status in MiB ("VmHWM", "VmRSS"), -1 when unreadable.
inline double ProcStatusMb(const std::string& field) {
  std::ifstream status("/proc/self/status");
  for (std::string line; std::getline(status, line);) {
    if (line.rfind(field + ":", 0) == 0) return std::stod(line.substr(field.size() + 1)) / 1024;
  }
  return -1;
}

// Resets the kernel's high-water mark (VmHWM) to the current resident size;
// false when /proc/self/clear_refs cannot be written.
inline bool ResetPeakRss() {
  std::ofstream clear("/proc/self/clear_refs");
  clear << "5";
  return bool(clear);
}

}  // namespace depth::bench

#endif  // DEPTH_BENCH_BENCH_SUPPORT_H_
