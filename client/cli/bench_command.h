// `depthctl bench`: one pair sent over and over with N calls in flight.
#ifndef DEPTH_CLIENT_CLI_BENCH_COMMAND_H_
#define DEPTH_CLIENT_CLI_BENCH_COMMAND_H_

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "client/client_options.h"
#include "client/messages.h"

namespace depth::client::cli {

struct BenchCommandOptions {
  ClientOptions client;
  std::string left_path;
  std::string right_path;
  // Calls in flight at any time.
  int concurrency = 1;
  // Stop after this many calls, or (when 0) after duration_s seconds.
  int64_t requests = 0;
  double duration_s = 0;
  StereoCallOptions call;
};

struct BenchReport {
  int64_t requests = 0;
  int64_t errors = 0;
  // Error count per status code name; TAG_MISMATCH for a response answering
  // another request.
  std::map<std::string, int64_t> errors_by_code;
  double seconds = 0;
  // Latencies of the successful calls, ms, sorted.
  std::vector<double> latencies_ms;
};

// Runs the calls; a failed call counts as an error, not as a failure of the
// run. INVALID_ARGUMENT for bad options, NOT_FOUND for unreadable images.
absl::StatusOr<BenchReport> RunBenchCalls(const BenchCommandOptions& options);

// `requests=M errors=E throughput=X/s p50_ms=.. p90_ms=.. p99_ms=..`
std::string FormatBenchReport(const BenchReport& report);

// Progress bar on a terminal, one `error_code=NAME count=N` line per code,
// then the FormatBenchReport line.
absl::Status RunBench(const BenchCommandOptions& options);

}  // namespace depth::client::cli

#endif  // DEPTH_CLIENT_CLI_BENCH_COMMAND_H_
