#include "server/app/pair_sizes.h"

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"

namespace depth::server {

absl::StatusOr<PairSizes> ParsePairSizes(absl::string_view text) {
  PairSizes out;
  if (text == "none") return out;
  for (absl::string_view entry : absl::StrSplit(text, ',')) {
    const std::vector<absl::string_view> parts = absl::StrSplit(entry, 'x');
    int width = 0, height = 0;
    if (parts.size() != 2 || !absl::SimpleAtoi(parts[0], &width) ||
        !absl::SimpleAtoi(parts[1], &height) || width < 1 || height < 1) {
      return absl::InvalidArgumentError(absl::StrCat(
          "'", entry, "' is not WIDTHxHEIGHT with both >= 1 (e.g. 640x480,1280x720, or none)"));
    }
    out.sizes.emplace_back(width, height);
  }
  return out;
}

std::string PairSizesText(const PairSizes& sizes) {
  if (sizes.sizes.empty()) return "none";
  return absl::StrJoin(sizes.sizes, ",", [](std::string* out, const cv::Size& size) {
    absl::StrAppend(out, size.width, "x", size.height);
  });
}

bool AbslParseFlag(absl::string_view text, PairSizes* sizes, std::string* error) {
  absl::StatusOr<PairSizes> parsed = ParsePairSizes(text);
  if (!parsed.ok()) {
    *error = std::string(parsed.status().message());
    return false;
  }
  *sizes = *std::move(parsed);
  return true;
}

std::string AbslUnparseFlag(const PairSizes& sizes) { return PairSizesText(sizes); }

}  // namespace depth::server
