// A list of pair sizes as one flag value: "640x480,1280x720" (width x
// height), or "none" for an empty list. --warmup_sizes's type.
#ifndef DEPTH_SERVER_APP_PAIR_SIZES_H_
#define DEPTH_SERVER_APP_PAIR_SIZES_H_

#include <string>
#include <vector>

#include <opencv2/core/types.hpp>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace depth::server {

struct PairSizes {
  std::vector<cv::Size> sizes;
};

// INVALID_ARGUMENT naming the entry that is not WIDTHxHEIGHT with both >= 1.
absl::StatusOr<PairSizes> ParsePairSizes(absl::string_view text);
std::string PairSizesText(const PairSizes& sizes);
// Abseil flag support (argument-dependent lookup).
bool AbslParseFlag(absl::string_view text, PairSizes* sizes, std::string* error);
std::string AbslUnparseFlag(const PairSizes& sizes);

}  // namespace depth::server

#endif  // DEPTH_SERVER_APP_PAIR_SIZES_H_
