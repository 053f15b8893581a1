// A one-line progress bar on stdout, drawn only when stdout is a terminal so
// that piped and logged output stays clean.
#ifndef DEPTH_CLIENT_CLI_PROGRESS_H_
#define DEPTH_CLIENT_CLI_PROGRESS_H_

#include <chrono>
#include <cstdint>
#include <string>

namespace depth::client::cli {

class ProgressBar {
 public:
  // `total` <= 0: unknown, only the count and rate are shown.
  ProgressBar(std::string label, int64_t total);
  // Erases the bar.
  ~ProgressBar();

  // Redraws at most every 100 ms. Not thread-safe: call from one thread.
  void Update(int64_t done);

  // Prints `line` and a newline on stdout above the bar (which the next
  // Update redraws).
  void PrintLine(const std::string& line);

 private:
  const std::string label_;
  const int64_t total_;
  const bool enabled_;
  const std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_draw_;
};

}  // namespace depth::client::cli

#endif  // DEPTH_CLIENT_CLI_PROGRESS_H_
