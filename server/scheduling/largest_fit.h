// Sizing against a memory budget, for admission's refusals and ServerInfo:
// the largest image of an aspect whose estimate fits, and byte counts as
// text. Pure functions; the estimates come from the engines through the seam.
#ifndef DEPTH_SERVER_SCHEDULING_LARGEST_FIT_H_
#define DEPTH_SERVER_SCHEDULING_LARGEST_FIT_H_

#include <cstdint>
#include <functional>
#include <string>

namespace depth::server {

// The largest size that fits `budget_bytes` under `estimate` (bytes of one
// item of width x height), keeping the aspect ratio of aspect_width x
// aspect_height (16:9 for ServerInfo, the request's own in refusals).
// Width and height 0 when not even 32 x 32-ish sizes fit.
struct LargestFit {
  int width = 0;
  int height = 0;
  int64_t pixels() const { return int64_t(width) * height; }
};
LargestFit LargestSizeWithin(int64_t budget_bytes, int aspect_width, int aspect_height,
                             const std::function<int64_t(int width, int height)>& estimate);

// "1.23 GB" style, for messages.
std::string FormatBytes(int64_t bytes);

}  // namespace depth::server

#endif  // DEPTH_SERVER_SCHEDULING_LARGEST_FIT_H_
