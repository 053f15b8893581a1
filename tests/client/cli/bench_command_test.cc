#include "client/cli/bench_command.h"

#include <gtest/gtest.h>

namespace depth::client::cli {
namespace {

TEST(FormatBenchReportTest, PrintsCountsThroughputAndPercentiles) {
  BenchReport report;
  report.requests = 101;
  report.errors = 1;
  report.seconds = 2.0;
  for (int i = 1; i <= 100; ++i) report.latencies_ms.push_back(i);
  EXPECT_EQ(FormatBenchReport(report),
            "requests=101 errors=1 throughput=50.50/s p50_ms=51.00 p90_ms=90.00 p99_ms=99.00");
}

TEST(RunBenchCallsTest, RejectsBadOptions) {
  BenchCommandOptions options;
  options.client.target = "127.0.0.1:1";
  options.requests = 1;
  options.concurrency = 0;
  EXPECT_EQ(RunBenchCalls(options).status().code(), absl::StatusCode::kInvalidArgument);
  options.concurrency = 1;
  options.duration_s = 1;  // Both bounds.
  EXPECT_EQ(RunBenchCalls(options).status().code(), absl::StatusCode::kInvalidArgument);
  options.duration_s = 0;
  options.left_path = "/no/left.png";
  EXPECT_EQ(RunBenchCalls(options).status().code(), absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace depth::client::cli
