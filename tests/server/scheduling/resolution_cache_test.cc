#include "server/scheduling/resolution_cache.h"

#include <gtest/gtest.h>

#include <vector>

namespace depth::server {
namespace {

TEST(ResolutionCacheTest, CreatesOnMissReusesOnHitEvictsLeastRecent) {
  std::vector<CacheEvent> events;
  ResolutionCache<int> cache({2, [&](CacheEvent e) { events.push_back(e); }});
  int made = 0;
  auto make = [&] { return std::make_unique<int>(++made); };
  EXPECT_EQ(cache.GetOrCreate({64, 32, 1}, make), 1);
  EXPECT_EQ(cache.GetOrCreate({128, 64, 1}, make), 2);
  EXPECT_EQ(cache.GetOrCreate({64, 32, 1}, make), 1);  // hit, now most recent
  EXPECT_EQ(cache.GetOrCreate({256, 128, 1}, make), 3);  // evicts 128x64
  EXPECT_EQ(cache.size(), 2u);
  EXPECT_EQ(cache.GetOrCreate({64, 32, 1}, make), 1);
  EXPECT_EQ(cache.GetOrCreate({128, 64, 1}, make), 4);  // was evicted
  EXPECT_EQ(cache.GetOrCreate({128, 64, 2}, make), 5);  // batch size is part of the key
  const std::vector<CacheEvent> expected = {
      CacheEvent::kMiss, CacheEvent::kMiss, CacheEvent::kHit, CacheEvent::kMiss,
      CacheEvent::kEviction, CacheEvent::kHit, CacheEvent::kMiss, CacheEvent::kEviction,
      CacheEvent::kMiss, CacheEvent::kEviction};
  EXPECT_EQ(events, expected);
}

}  // namespace
}  // namespace depth::server
