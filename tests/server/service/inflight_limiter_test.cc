#include "server/service/inflight_limiter.h"

#include <gtest/gtest.h>

#include <utility>

namespace depth::server {
namespace {

TEST(InflightLimiterTest, ACallerBeyondTheLimitIsRefusedOthersAreNot) {
  InflightLimiter limiter(2);
  absl::StatusOr<InflightLimiter::Slot> a = limiter.Acquire("client:a");
  absl::StatusOr<InflightLimiter::Slot> b = limiter.Acquire("client:a");
  ASSERT_TRUE(a.ok() && b.ok());
  absl::StatusOr<InflightLimiter::Slot> c = limiter.Acquire("client:a");
  EXPECT_EQ(c.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(c.status().message().find("client:a"), std::string::npos) << c.status();
  EXPECT_NE(c.status().message().find("--max_inflight_per_client=2"), std::string::npos);
  EXPECT_TRUE(limiter.Acquire("client:b").ok());
  EXPECT_EQ(limiter.InFlight("client:a"), 2u);
  a->Release();
  EXPECT_EQ(limiter.InFlight("client:a"), 1u);
  EXPECT_TRUE(limiter.Acquire("client:a").ok());  // released again at once
}

TEST(InflightLimiterTest, SlotsReleaseOnceWhenMovedOrDestroyed) {
  InflightLimiter limiter(1);
  {
    InflightLimiter::Slot moved;
    {
      InflightLimiter::Slot slot = *limiter.Acquire("peer:x");
      moved = std::move(slot);
    }
    EXPECT_EQ(limiter.InFlight("peer:x"), 1u);
    moved.Release();
    moved.Release();
    EXPECT_EQ(limiter.InFlight("peer:x"), 0u);
  }
  EXPECT_EQ(limiter.InFlight("peer:x"), 0u);
}

TEST(InflightLimiterTest, ZeroMeansNoLimit) {
  InflightLimiter limiter(0);
  for (int i = 0; i < 1000; ++i) ASSERT_TRUE(limiter.Acquire("peer:x").ok());
  EXPECT_EQ(limiter.InFlight("peer:x"), 0u);
}

}  // namespace
}  // namespace depth::server
