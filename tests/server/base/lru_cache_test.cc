#include "server/base/lru_cache.h"

#include <gtest/gtest.h>

#include <memory>
#include <string>
#include <vector>

#include "server/base/resolution_key.h"

namespace depth::server {
namespace {

TEST(LruCacheTest, CreatesOnMissReusesOnHitEvictsLeastRecent) {
  std::vector<CacheEvent> events;
  LruCache<ResolutionKey, int>::Options options;
  options.max_entries = 2;
  options.on_event = [&](CacheEvent e) { events.push_back(e); };
  LruCache<ResolutionKey, int> cache(options);
  int made = 0;
  auto make = [&] { return ++made; };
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

// Values that log their construction and destruction by name.
struct Logged {
  Logged(std::string name, std::vector<std::string>* log) : name(std::move(name)), log(log) {
    log->push_back("make " + this->name);
  }
  Logged(Logged&& other) noexcept : name(std::move(other.name)), log(other.log) {
    other.log = nullptr;
  }
  ~Logged() {
    if (log != nullptr) log->push_back("drop " + name);
  }
  std::string name;
  std::vector<std::string>* log;
};

TEST(LruCacheTest, EvictsBeforeMakingTheSuccessor) {
  std::vector<std::string> log;
  LruCache<std::string, Logged>::Options options;
  options.max_entries = 1;
  LruCache<std::string, Logged> cache(options);
  cache.GetOrCreate("a", [&] { return Logged("a", &log); });
  cache.GetOrCreate("b", [&] { return Logged("b", &log); });
  // The one entry's value is gone before its successor is built, so both
  // never exist at once.
  const std::vector<std::string> expected = {"make a", "drop a", "make b"};
  EXPECT_EQ(log, expected);
}

TEST(LruCacheTest, FindNeverCreatesButRefreshesRecency) {
  std::vector<CacheEvent> events;
  LruCache<std::string, int>::Options options;
  options.max_entries = 2;
  options.on_event = [&](CacheEvent e) { events.push_back(e); };
  LruCache<std::string, int> cache(options);
  EXPECT_EQ(cache.Find("a"), nullptr);
  EXPECT_EQ(cache.size(), 0u);
  cache.InsertIfAbsent("a", 1);
  cache.InsertIfAbsent("b", 2);
  ASSERT_NE(cache.Find("a"), nullptr);  // a is now the most recent
  EXPECT_EQ(*cache.Find("a"), 1);
  cache.InsertIfAbsent("c", 3);  // evicts b, the least recent
  EXPECT_EQ(cache.Find("b"), nullptr);
  EXPECT_EQ(cache.size(), 2u);
  const std::vector<CacheEvent> expected = {CacheEvent::kMiss, CacheEvent::kHit,
                                            CacheEvent::kHit, CacheEvent::kEviction,
                                            CacheEvent::kMiss};
  EXPECT_EQ(events, expected);
}

TEST(LruCacheTest, InsertIfAbsentKeepsThePresentValueAndItsRecency) {
  std::vector<CacheEvent> events;
  LruCache<std::string, std::shared_ptr<int>>::Options options;
  options.max_entries = 2;
  options.on_event = [&](CacheEvent e) { events.push_back(e); };
  LruCache<std::string, std::shared_ptr<int>> cache(options);
  const std::shared_ptr<int> first = std::make_shared<int>(1);
  EXPECT_EQ(cache.InsertIfAbsent("a", first), first);
  cache.InsertIfAbsent("b", std::make_shared<int>(2));
  // A second copy of a: the first one stays, and a stays the least recent.
  EXPECT_EQ(cache.InsertIfAbsent("a", std::make_shared<int>(1)), first);
  EXPECT_TRUE(events.empty());  // no hit or miss, nothing evicted
  cache.InsertIfAbsent("c", std::make_shared<int>(3));
  EXPECT_EQ(events, std::vector<CacheEvent>{CacheEvent::kEviction});
  EXPECT_EQ(cache.Find("a"), nullptr);
  ASSERT_NE(cache.Find("b"), nullptr);
}

TEST(LruCacheTest, ByteBudgetEvictsTheLeastRecentButKeepsTheNewestAlone) {
  std::vector<CacheEvent> events;
  LruCache<std::string, std::string>::Options options;
  options.max_entries = 10;
  options.max_bytes = 10;
  options.bytes_of = [](const std::string& value) { return value.size(); };
  options.on_event = [&](CacheEvent e) {
    if (e == CacheEvent::kEviction) events.push_back(e);
  };
  LruCache<std::string, std::string> cache(options);
  cache.InsertIfAbsent("a", std::string(4, 'a'));
  cache.InsertIfAbsent("b", std::string(4, 'b'));
  cache.GetOrCreate("c", [] { return std::string(2, 'c'); });  // exactly 10 bytes
  EXPECT_EQ(cache.size(), 3u);
  EXPECT_TRUE(events.empty());
  ASSERT_NE(cache.Find("a"), nullptr);  // b is now the least recent
  cache.InsertIfAbsent("d", std::string(3, 'd'));  // 13 bytes: b goes
  EXPECT_EQ(events.size(), 1u);
  EXPECT_EQ(cache.size(), 3u);
  EXPECT_EQ(cache.Find("b"), nullptr);
  // Above the budget on its own: everything else goes, the newest stays.
  cache.InsertIfAbsent("huge", std::string(25, 'h'));
  EXPECT_EQ(events.size(), 4u);
  EXPECT_EQ(cache.size(), 1u);
  ASSERT_NE(cache.Find("huge"), nullptr);
  // The next entry evicts it (its bytes are no longer counted afterwards).
  cache.InsertIfAbsent("e", std::string(6, 'e'));
  EXPECT_EQ(events.size(), 5u);
  cache.InsertIfAbsent("f", std::string(4, 'f'));
  EXPECT_EQ(events.size(), 5u);
  EXPECT_EQ(cache.size(), 2u);
}

TEST(LruCacheTest, ZeroBytesMeansNoByteCapAndZeroEntriesMeansOne) {
  LruCache<int, std::string>::Options options;
  options.max_entries = 3;
  options.max_bytes = 0;
  options.bytes_of = [](const std::string& value) { return value.size(); };
  LruCache<int, std::string> unbounded_bytes(options);
  for (int i = 0; i < 3; ++i) unbounded_bytes.InsertIfAbsent(i, std::string(1000, 'x'));
  EXPECT_EQ(unbounded_bytes.size(), 3u);

  options.max_entries = 0;
  LruCache<int, std::string> one(options);
  one.InsertIfAbsent(1, "one");
  one.InsertIfAbsent(2, "two");
  EXPECT_EQ(one.size(), 1u);
  ASSERT_NE(one.Find(2), nullptr);
}

}  // namespace
}  // namespace depth::server
