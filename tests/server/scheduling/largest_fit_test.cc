#include "server/scheduling/largest_fit.h"

#include <gtest/gtest.h>

#include <cstdint>

namespace depth::server {
namespace {

TEST(LargestFitTest, LargestSizeWithinIsTheLastSizeThatFits) {
  const auto area = [](int w, int h) { return int64_t(w) * h; };
  const LargestFit fit = LargestSizeWithin(1600 * 900, 16, 9, area);
  EXPECT_EQ(fit.width, 1600);
  EXPECT_EQ(fit.height, 900);
  // An estimate growing faster than the area, as a correlation volume does.
  const auto volume = [](int w, int h) { return int64_t(w) * w * h; };
  const int64_t budget = int64_t(3) << 30;
  const LargestFit cubic = LargestSizeWithin(budget, 16, 9, volume);
  EXPECT_LE(volume(cubic.width, cubic.height), budget);
  EXPECT_GT(volume(cubic.width + 2, cubic.height + 1), budget);
  EXPECT_NEAR(double(cubic.width) / cubic.height, 16.0 / 9, 0.01);
  EXPECT_EQ(LargestSizeWithin(1, 16, 9, area).pixels(), 0);
}

TEST(LargestFitTest, FormatBytes) {
  EXPECT_EQ(FormatBytes(int64_t{3} << 30), "3.00 GiB");
  EXPECT_EQ(FormatBytes(int64_t{300} << 20), "300 MiB");
}

}  // namespace
}  // namespace depth::server
