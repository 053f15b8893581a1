#include "server/scheduling/batch_queue.h"

#include <gtest/gtest.h>

namespace depth::server {
namespace {

const absl::Time kT0 = absl::FromUnixSeconds(1000);

BatchingOptions Options(size_t max_batch, int64_t delay_us, size_t max_queue = 16) {
  BatchingOptions o;
  o.max_batch_size = max_batch;
  o.max_queue_delay_us = delay_us;
  o.max_queue = max_queue;
  return o;
}

TEST(BatchQueueTest, FullBatchIsReadyAtOnce) {
  BatchQueue<int> q(Options(3, 20000));
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(q.Push(i, "64x64", kT0).ok());
  auto batch = q.PopReady(kT0);
  ASSERT_TRUE(batch.has_value());
  EXPECT_EQ(*batch, (std::vector<int>{0, 1, 2}));
  EXPECT_TRUE(q.empty());
}

TEST(BatchQueueTest, PartialBatchWaitsForTheDelay) {
  BatchQueue<int> q(Options(4, 20000));
  ASSERT_TRUE(q.Push(7, "k", kT0).ok());
  ASSERT_TRUE(q.Push(8, "k", kT0 + absl::Milliseconds(5)).ok());
  EXPECT_FALSE(q.PopReady(kT0 + absl::Milliseconds(19)).has_value());
  ASSERT_EQ(q.NextReadyTime(), kT0 + absl::Milliseconds(20));
  auto batch = q.PopReady(kT0 + absl::Milliseconds(20));
  ASSERT_TRUE(batch.has_value());
  EXPECT_EQ(*batch, (std::vector<int>{7, 8}));
}

TEST(BatchQueueTest, OnlyEqualKeysShareABatch) {
  BatchQueue<int> q(Options(4, 0));
  ASSERT_TRUE(q.Push(1, "a", kT0).ok());
  ASSERT_TRUE(q.Push(2, "b", kT0 + absl::Microseconds(1)).ok());
  ASSERT_TRUE(q.Push(3, "a", kT0 + absl::Microseconds(2)).ok());
  auto first = q.PopReady(kT0 + absl::Milliseconds(1));
  ASSERT_TRUE(first.has_value());
  EXPECT_EQ(*first, (std::vector<int>{1, 3}));
  auto second = q.PopReady(kT0 + absl::Milliseconds(1));
  ASSERT_TRUE(second.has_value());
  EXPECT_EQ(*second, (std::vector<int>{2}));
  EXPECT_FALSE(q.PopReady(kT0 + absl::Milliseconds(1)).has_value());
}

TEST(BatchQueueTest, OldestKeyGoesFirstAndBatchesAreCapped) {
  BatchQueue<int> q(Options(2, 0));
  ASSERT_TRUE(q.Push(20, "early", kT0).ok());
  ASSERT_TRUE(q.Push(10, "late", kT0 + absl::Milliseconds(1)).ok());
  ASSERT_TRUE(q.Push(21, "early", kT0 + absl::Milliseconds(2)).ok());
  ASSERT_TRUE(q.Push(22, "early", kT0 + absl::Milliseconds(3)).ok());
  const absl::Time later = kT0 + absl::Seconds(1);
  EXPECT_EQ(*q.PopReady(later), (std::vector<int>{20, 21}));
  EXPECT_EQ(*q.PopReady(later), (std::vector<int>{10}));
  EXPECT_EQ(*q.PopReady(later), (std::vector<int>{22}));
}

TEST(BatchQueueTest, FullQueueIsRetryable) {
  BatchQueue<int> q(Options(4, 1000, /*max_queue=*/2));
  ASSERT_TRUE(q.Push(1, "k", kT0).ok());
  ASSERT_TRUE(q.Push(2, "k", kT0).ok());
  absl::Status s = q.Push(3, "k", kT0);
  EXPECT_EQ(s.code(), absl::StatusCode::kUnavailable);
  EXPECT_NE(s.message().find("queue full"), absl::string_view::npos);
  EXPECT_EQ(q.size(), 2u);
}

TEST(BatchQueueTest, PopAnyIgnoresTheDelay) {
  BatchQueue<int> q(Options(4, 1000000));
  ASSERT_TRUE(q.Push(5, "k", kT0).ok());
  EXPECT_FALSE(q.PopReady(kT0).has_value());
  EXPECT_EQ(*q.PopAny(), (std::vector<int>{5}));
  EXPECT_FALSE(q.NextReadyTime().has_value());
}

TEST(BatchingOptionsTest, RejectsNonsense) {
  EXPECT_FALSE(ValidateBatchingOptions(Options(0, 0)).ok());
  EXPECT_FALSE(ValidateBatchingOptions(Options(1, -1)).ok());
  EXPECT_FALSE(ValidateBatchingOptions(Options(1, 0, 0)).ok());
  EXPECT_TRUE(ValidateBatchingOptions(Options(1, 0, 1)).ok());
}


TEST(BatchQueueTest, ACostCapCutsBatchesAndMakesThemReadyAtOnce) {
  // Each task costs its value; at most 100 per batch.
  BatchQueue<int> q(Options(8, 1'000'000), [](const int& x) { return int64_t(x); }, 100);
  for (int x : {40, 50, 30, 90}) ASSERT_TRUE(q.Push(x, "k", kT0).ok());
  // Long before the delay: the cap already filled a batch.
  auto first = q.PopReady(kT0);
  ASSERT_TRUE(first.has_value());
  EXPECT_EQ(*first, (std::vector<int>{40, 50}));
  auto second = q.PopReady(kT0);
  ASSERT_TRUE(second.has_value());
  EXPECT_EQ(*second, (std::vector<int>{30}));
  // The last one fits alone: it waits for companions as usual.
  EXPECT_FALSE(q.PopReady(kT0).has_value());
  auto last = q.PopReady(kT0 + absl::Seconds(1));
  ASSERT_TRUE(last.has_value());
  EXPECT_EQ(*last, (std::vector<int>{90}));
}

// --- Flows and classes -------------------------------------------------

Flow Of(std::string id, Priority priority = Priority::kNormal, double weight = 1) {
  return Flow{std::move(id), priority, weight};
}

// Pops batches until the queue is empty, at a time when all are ready.
std::vector<int> Drain(BatchQueue<int>& q) {
  std::vector<int> order;
  while (auto batch = q.PopReady(kT0 + absl::Hours(1))) {
    order.insert(order.end(), batch->begin(), batch->end());
  }
  return order;
}

TEST(BatchQueueFairnessTest, AStreamFrameOvertakesAnotherFlowsBacklog) {
  BatchQueue<int> q(Options(1, 0));
  for (int i = 0; i < 8; ++i) ASSERT_TRUE(q.Push(i, "k", Of("flood"), kT0).ok());
  EXPECT_EQ(*q.PopReady(kT0), std::vector<int>{0});  // in progress
  ASSERT_TRUE(q.Push(100, "k", Of("stream"), kT0 + absl::Milliseconds(1)).ok());
  EXPECT_EQ(Drain(q), (std::vector<int>{100, 1, 2, 3, 4, 5, 6, 7}));
}

TEST(BatchQueueFairnessTest, BackloggedFlowsAlternate) {
  BatchQueue<int> q(Options(1, 0));
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(q.Push(i, "k", Of("a"), kT0).ok());
  for (int i = 10; i < 13; ++i) ASSERT_TRUE(q.Push(i, "k", Of("b"), kT0).ok());
  EXPECT_EQ(Drain(q), (std::vector<int>{0, 10, 1, 11, 2, 12}));
}

TEST(BatchQueueFairnessTest, WeightsSetTheShares) {
  BatchQueue<int> q(Options(1, 0, /*max_queue=*/64));
  for (int i = 0; i < 30; ++i) {
    ASSERT_TRUE(q.Push(i, "k", Of("heavy", Priority::kNormal, 2), kT0).ok());
    ASSERT_TRUE(q.Push(100 + i, "k", Of("light"), kT0).ok());
  }
  int heavy = 0;
  for (int n = 0; n < 30; ++n) heavy += q.PopReady(kT0)->front() < 100;
  EXPECT_EQ(heavy, 20);
}

TEST(BatchQueueFairnessTest, AnIdleFlowEarnsNoCredit) {
  BatchQueue<int> q(Options(1, 0, /*max_queue=*/64));
  for (int i = 0; i < 10; ++i) ASSERT_TRUE(q.Push(i, "k", Of("early"), kT0).ok());
  for (int n = 0; n < 8; ++n) q.PopReady(kT0);  // "early" alone: the whole server
  for (int i = 10; i < 13; ++i) ASSERT_TRUE(q.Push(i, "k", Of("late"), kT0).ok());
  // "late" was idle while "early" ran 8: it gets its share from now on,
  // not 8 in a row.
  EXPECT_EQ(Drain(q), (std::vector<int>{10, 8, 11, 9, 12}));
}

TEST(BatchQueueFairnessTest, EqualKeysShareABatchAcrossFlows) {
  BatchQueue<int> q(Options(3, 0));
  ASSERT_TRUE(q.Push(1, "k", Of("a"), kT0).ok());
  ASSERT_TRUE(q.Push(2, "k", Of("a"), kT0).ok());
  ASSERT_TRUE(q.Push(3, "other", Of("b"), kT0).ok());
  ASSERT_TRUE(q.Push(4, "k", Of("b"), kT0).ok());
  // Start tags: a's 0 and 1, b's 0 and 1. The batch takes k's tasks in tag
  // order, whichever flow they come from.
  EXPECT_EQ(*q.PopReady(kT0), (std::vector<int>{1, 2, 4}));
  EXPECT_EQ(*q.PopReady(kT0), std::vector<int>{3});
}

TEST(BatchQueuePriorityTest, HighArrivingBehindNormalRunsNext) {
  BatchQueue<int> q(Options(1, 0));
  for (int i = 0; i < 5; ++i) ASSERT_TRUE(q.Push(i, "k", Of("batch-job"), kT0).ok());
  ASSERT_TRUE(q.Push(99, "k", Of("operator", Priority::kHigh), kT0 + absl::Seconds(1)).ok());
  EXPECT_EQ(*q.PopReady(kT0 + absl::Seconds(1)), std::vector<int>{99});
  EXPECT_EQ(*q.PopReady(kT0 + absl::Seconds(1)), std::vector<int>{0});
}

TEST(BatchQueuePriorityTest, BackgroundRunsOnlyWhenNothingElseWaits) {
  BatchQueue<int> q(Options(1, 0));
  ASSERT_TRUE(q.Push(1, "k", Of("bulk", Priority::kBackground), kT0).ok());
  ASSERT_TRUE(q.Push(2, "k", Of("bulk", Priority::kBackground), kT0).ok());
  ASSERT_TRUE(q.Push(10, "k", Of("robot"), kT0 + absl::Seconds(1)).ok());
  ASSERT_TRUE(q.Push(20, "k", Of("operator", Priority::kHigh), kT0 + absl::Seconds(2)).ok());
  EXPECT_EQ(Drain(q), (std::vector<int>{20, 10, 1, 2}));
}

TEST(BatchQueuePriorityTest, AHigherClassWaitingForCompanionsHoldsLowerOnes) {
  BatchQueue<int> q(Options(4, /*delay_us=*/1000));
  ASSERT_TRUE(q.Push(1, "k", Of("bulk", Priority::kBackground), kT0).ok());
  const absl::Time high_pushed = kT0 + absl::Seconds(1);
  ASSERT_TRUE(q.Push(2, "k", Of("robot", Priority::kHigh), high_pushed).ok());
  // The background task has waited long enough, but running it now would
  // put it before the high one.
  EXPECT_FALSE(q.PopReady(high_pushed).has_value());
  EXPECT_EQ(q.NextReadyTime(), high_pushed + absl::Milliseconds(1));
  EXPECT_EQ(*q.PopReady(high_pushed + absl::Milliseconds(1)), std::vector<int>{2});
  EXPECT_EQ(*q.PopReady(high_pushed + absl::Milliseconds(1)), std::vector<int>{1});
}

TEST(BatchQueuePriorityTest, ClassesNeverShareABatch) {
  BatchQueue<int> q(Options(4, 0));
  ASSERT_TRUE(q.Push(1, "k", Of("a", Priority::kHigh), kT0).ok());
  ASSERT_TRUE(q.Push(2, "k", Of("a"), kT0).ok());
  EXPECT_EQ(*q.PopReady(kT0), std::vector<int>{1});
  EXPECT_EQ(*q.PopReady(kT0), std::vector<int>{2});
}

TEST(BatchQueuePriorityTest, OneFlowAloneKeepsArrivalOrderInEveryClass) {
  BatchQueue<int> q(Options(1, 0));
  for (int i = 0; i < 4; ++i) {
    ASSERT_TRUE(q.Push(i, "k", Of("only", Priority::kBackground), kT0).ok());
  }
  EXPECT_EQ(Drain(q), (std::vector<int>{0, 1, 2, 3}));
  EXPECT_TRUE(q.empty());
}

}  // namespace
}  // namespace depth::server
