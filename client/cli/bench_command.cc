#include "client/cli/bench_command.h"

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <mutex>
#include <thread>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client/cli/progress.h"
#include "client/depth_client.h"

namespace depth::client::cli {
namespace {

using Clock = std::chrono::steady_clock;

double Percentile(const std::vector<double>& sorted, double p) {
  if (sorted.empty()) return 0.0;
  const size_t rank = static_cast<size_t>(p / 100.0 * (sorted.size() - 1) + 0.5);
  return sorted[std::min(rank, sorted.size() - 1)];
}

// Keeps `concurrency` calls in flight from the completion callbacks and
// records their outcomes.
class BenchRun {
 public:
  BenchRun(const BenchCommandOptions& options, DepthClient& client, StereoFrame frame)
      : options_(options), client_(client), frame_(std::move(frame)), start_(Clock::now()) {}

  BenchReport Run() {
    {
      ProgressBar progress("bench", options_.requests);
      for (int i = 0; i < options_.concurrency; ++i) StartNext();
      std::unique_lock<std::mutex> lock(mu_);
      while (!idle_.wait_for(lock, std::chrono::milliseconds(100),
                             [this] { return in_flight_ == 0; })) {
        progress.Update(report_.requests);
      }
    }
    report_.seconds = std::chrono::duration<double>(Clock::now() - start_).count();
    std::sort(report_.latencies_ms.begin(), report_.latencies_ms.end());
    return report_;
  }

 private:
  bool MoreToSend() const {
    if (options_.requests > 0) return issued_ < options_.requests;
    return Clock::now() - start_ < std::chrono::duration<double>(options_.duration_s);
  }

  void StartNext() {
    StereoFrame frame = frame_;
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (!MoreToSend()) return;
      frame.tag = absl::StrCat("bench-", issued_++);
      ++in_flight_;
    }
    const Clock::time_point sent = Clock::now();
    const std::string tag = frame.tag;
    client_.EstimateStereoAsync(frame, options_.call,
                                [this, sent, tag](absl::StatusOr<StereoResult> result) {
                                  Record(result, tag, Clock::now() - sent);
                                  StartNext();
                                  std::lock_guard<std::mutex> lock(mu_);
                                  if (--in_flight_ == 0) idle_.notify_all();
                                });
  }

  void Record(const absl::StatusOr<StereoResult>& result, const std::string& tag,
              Clock::duration latency) {
    std::lock_guard<std::mutex> lock(mu_);
    ++report_.requests;
    std::string error;
    if (!result.ok()) {
      error = absl::StatusCodeToString(result.status().code());
    } else if (result->response.tag() != tag) {
      error = "TAG_MISMATCH";
    }
    if (error.empty()) {
      report_.latencies_ms.push_back(std::chrono::duration<double, std::milli>(latency).count());
    } else {
      ++report_.errors;
      ++report_.errors_by_code[error];
    }
  }

  const BenchCommandOptions& options_;
  DepthClient& client_;
  const StereoFrame frame_;
  const Clock::time_point start_;

  std::mutex mu_;
  std::condition_variable idle_;
  int64_t issued_ = 0;    // Guarded by mu_.
  int in_flight_ = 0;     // Guarded by mu_.
  BenchReport report_;    // Guarded by mu_.
};

}  // namespace

absl::StatusOr<BenchReport> RunBenchCalls(const BenchCommandOptions& options) {
  if (options.concurrency < 1) return absl::InvalidArgumentError("--concurrency must be >= 1");
  if ((options.requests > 0) == (options.duration_s > 0)) {
    return absl::InvalidArgumentError("give exactly one of --requests and --duration_s");
  }
  absl::StatusOr<StereoFrame> frame = StereoFrameFromFiles(options.left_path, options.right_path);
  if (!frame.ok()) return frame.status();
  absl::StatusOr<std::unique_ptr<DepthClient>> client = DepthClient::Create(options.client);
  if (!client.ok()) return client.status();
  return BenchRun(options, **client, *std::move(frame)).Run();
}

std::string FormatBenchReport(const BenchReport& report) {
  const double throughput = report.seconds > 0 ? report.requests / report.seconds : 0.0;
  return absl::StrFormat(
      "requests=%d errors=%d throughput=%.2f/s p50_ms=%.2f p90_ms=%.2f p99_ms=%.2f",
      report.requests, report.errors, throughput, Percentile(report.latencies_ms, 50),
      Percentile(report.latencies_ms, 90), Percentile(report.latencies_ms, 99));
}

absl::Status RunBench(const BenchCommandOptions& options) {
  absl::StatusOr<BenchReport> report = RunBenchCalls(options);
  if (!report.ok()) return report.status();
  for (const auto& [code, count] : report->errors_by_code) {
    std::printf("error_code=%s count=%lld\n", code.c_str(), static_cast<long long>(count));
  }
  std::printf("%s\n", FormatBenchReport(*report).c_str());
  return absl::OkStatus();
}

}  // namespace depth::client::cli
