#include "server/service/server_metrics.h"

#include <gtest/gtest.h>

#include <map>
#include <string>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"

namespace depth::server {
namespace {

bool Has(const std::string& text, const std::string& line) {
  return text.find("\n" + line) != std::string::npos || text.rfind(line, 0) == 0;
}

TEST(ServerMetricsTest, AStereoCallRecordsItsStagesAndIterations) {
  ServerMetrics metrics;
  depth::v1::Timings timings;
  timings.set_decode_ms(2);
  timings.set_queue_ms(3);
  timings.set_stereo_ms(40);
  timings.set_encode_ms(5);
  StereoJobResult result;
  result.output.iterations_run = 12;
  result.output.budget_cut = true;
  metrics.RecordStereoCall(timings, result);
  const std::string text = metrics.Serialize();
  for (const char* stage : {"decode", "queue", "stereo", "encode"}) {
    EXPECT_TRUE(Has(text, std::string("depth_stage_latency_seconds_count{stage=\"") + stage +
                              "\"} 1"))
        << stage << "\n" << text;
  }
  // No VFM ran: no VFM stage.
  EXPECT_EQ(text.find("stage=\"vfm\""), std::string::npos) << text;
  EXPECT_TRUE(Has(text, "depth_iterations_run_count 1")) << text;
  EXPECT_TRUE(Has(text, "depth_budget_cut_requests_total 1")) << text;
}

TEST(ServerMetricsTest, RequestsCountByRpcAndCode) {
  ServerMetrics metrics;
  metrics.RecordRequest("EstimateStereo", absl::StatusCode::kOk, 0.1);
  metrics.RecordRequest("EstimateStereo", absl::StatusCode::kUnavailable, 0.1);
  metrics.RecordRequest("EstimateStereo", absl::StatusCode::kUnavailable, 0.1);
  const std::string text = metrics.Serialize();
  std::map<std::string, std::string> counts;  // code -> value
  for (absl::string_view line : absl::StrSplit(text, '\n')) {
    if (!absl::StartsWith(line, "depth_requests_total{")) continue;
    EXPECT_TRUE(absl::StrContains(line, "rpc=\"EstimateStereo\"")) << line;
    for (const char* code : {"OK", "UNAVAILABLE"}) {
      if (absl::StrContains(line, absl::StrCat("code=\"", code, "\""))) {
        counts[code] = std::string(line.substr(line.rfind(' ') + 1));
      }
    }
  }
  EXPECT_EQ(counts["OK"], "1") << text;
  EXPECT_EQ(counts["UNAVAILABLE"], "2") << text;
}

}  // namespace
}  // namespace depth::server
