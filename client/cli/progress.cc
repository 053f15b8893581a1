#include "client/cli/progress.h"

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <utility>

namespace depth::client::cli {
namespace {

constexpr int kBarWidth = 30;

}  // namespace

ProgressBar::ProgressBar(std::string label, int64_t total)
    : label_(std::move(label)),
      total_(total),
      enabled_(isatty(STDOUT_FILENO) != 0),
      start_(std::chrono::steady_clock::now()) {}

ProgressBar::~ProgressBar() {
  if (!enabled_) return;
  std::printf("\r\033[K");
  std::fflush(stdout);
}

void ProgressBar::Update(int64_t done) {
  if (!enabled_) return;
  const auto now = std::chrono::steady_clock::now();
  if (now - last_draw_ < std::chrono::milliseconds(100)) return;
  last_draw_ = now;
  const double seconds = std::chrono::duration<double>(now - start_).count();
  const double rate = seconds > 0 ? done / seconds : 0.0;
  if (total_ > 0) {
    const int filled = static_cast<int>(kBarWidth * std::min<int64_t>(done, total_) / total_);
    std::printf("\r\033[K%s [%s%s] %lld/%lld %.1f/s", label_.c_str(),
                std::string(filled, '#').c_str(), std::string(kBarWidth - filled, '.').c_str(),
                static_cast<long long>(done), static_cast<long long>(total_), rate);
  } else {
    std::printf("\r\033[K%s %lld %.1f/s", label_.c_str(), static_cast<long long>(done), rate);
  }
  std::fflush(stdout);
}

void ProgressBar::PrintLine(const std::string& line) {
  std::printf("%s%s\n", enabled_ ? "\r\033[K" : "", line.c_str());
  // Draw again at the next Update.
  last_draw_ = {};
  std::fflush(stdout);
}

}  // namespace depth::client::cli
