#include "server/scheduling/largest_fit.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_format.h"

namespace depth::server {

LargestFit LargestSizeWithin(int64_t budget_bytes, int aspect_width, int aspect_height,
                             const std::function<int64_t(int, int)>& estimate) {
  const double aspect = double(std::max(aspect_width, 1)) / std::max(aspect_height, 1);
  const auto size_for = [aspect](int height) {
    return LargestFit{std::max(1, int(std::lround(height * aspect))), height};
  };
  // Estimates grow with the size: bisect the height.
  int lo = 0, hi = 1;
  while (hi < (1 << 16) && estimate(size_for(hi).width, hi) <= budget_bytes) {
    lo = hi;
    hi *= 2;
  }
  if (lo == 0 && estimate(size_for(1).width, 1) > budget_bytes) return {};
  while (hi - lo > 1) {
    const int mid = lo + (hi - lo) / 2;
    if (estimate(size_for(mid).width, mid) <= budget_bytes) {
      lo = mid;
    } else {
      hi = mid;
    }
  }
  return lo == 0 ? LargestFit{} : size_for(lo);
}

std::string FormatBytes(int64_t bytes) {
  if (bytes >= (int64_t{1} << 30)) return absl::StrFormat("%.2f GiB", double(bytes) / (1 << 30));
  return absl::StrFormat("%.0f MiB", double(bytes) / (1 << 20));
}

}  // namespace depth::server
