// Reading one value out of a Prometheus text exposition (the server's
// /metrics body, or ServerMetrics::Serialize()).
#ifndef DEPTH_TESTS_SUPPORT_METRICS_TEXT_H_
#define DEPTH_TESTS_SUPPORT_METRICS_TEXT_H_

#include <optional>
#include <string>

namespace depth::testing {

// The value of `series` (its name and labels as printed, e.g.
// `depth_memory_bytes{state="peak"}`); nullopt when the text has none.
inline std::optional<double> MetricValue(const std::string& text, const std::string& series) {
  // At a line's start: the HELP lines name the families too.
  const std::string line = "\n" + series + " ";
  const size_t at = text.find(line);
  if (at == std::string::npos) return std::nullopt;
  return std::stod(text.substr(at + line.size()));
}

}  // namespace depth::testing

#endif  // DEPTH_TESTS_SUPPORT_METRICS_TEXT_H_
