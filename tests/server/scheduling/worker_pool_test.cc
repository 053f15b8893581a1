#include "server/scheduling/worker_pool.h"

#include <gtest/gtest.h>

#include <atomic>
#include <future>
#include <stdexcept>
#include <thread>
#include <vector>

#include "absl/synchronization/notification.h"

namespace depth::server {
namespace {

using Pool = WorkerPool<int, int>;

// Squares its inputs; records batch sizes; can block or throw on demand.
class SquareRunner final : public BatchRunner<int, int> {
 public:
  struct Shared {
    absl::Mutex mu;
    std::vector<size_t> batch_sizes ABSL_GUARDED_BY(mu);
    std::vector<int> inputs ABSL_GUARDED_BY(mu);  // in the order computed
    std::atomic<int> computed{0};
    absl::Notification* gate = nullptr;  // when set, Run waits for it
  };
  explicit SquareRunner(Shared* shared) : shared_(shared) {}
  absl::StatusOr<std::vector<int>> Run(const std::vector<const int*>& batch) override {
    if (shared_->gate) shared_->gate->WaitForNotification();
    {
      absl::MutexLock lock(&shared_->mu);
      shared_->batch_sizes.push_back(batch.size());
      for (const int* x : batch) shared_->inputs.push_back(*x);
    }
    std::vector<int> out;
    for (const int* x : batch) {
      if (*x < 0) throw std::runtime_error("negative input");
      out.push_back(*x * *x);
      ++shared_->computed;
    }
    return out;
  }

 private:
  Shared* shared_;
};

WorkerPoolOptions Options(int workers, size_t max_batch, int64_t delay_us, size_t max_queue = 64,
                          const Clock* clock = nullptr) {
  WorkerPoolOptions o;
  o.clock = clock;
  o.name = "test";
  o.workers = workers;
  o.batching.max_batch_size = max_batch;
  o.batching.max_queue_delay_us = delay_us;
  o.batching.max_queue = max_queue;
  return o;
}

std::unique_ptr<Pool> MakePool(const WorkerPoolOptions& options, SquareRunner::Shared* shared,
                               PoolObserver* observer = nullptr) {
  auto pool = Pool::Create(
      options,
      [shared](int) -> absl::StatusOr<std::unique_ptr<Pool::Runner>> {
        return std::make_unique<SquareRunner>(shared);
      },
      observer);
  EXPECT_TRUE(pool.ok()) << pool.status();
  return std::move(*pool);
}

struct Result {
  std::promise<absl::StatusOr<int>> promise;
  std::future<absl::StatusOr<int>> future = promise.get_future();
};

Pool::Item MakeItem(int value, Result* result, std::string key = "k") {
  Pool::Item item;
  item.input = value;
  item.batch_key = std::move(key);
  item.done = [result](absl::StatusOr<int> r, const ItemTiming&) { result->promise.set_value(r); };
  return item;
}

TEST(WorkerPoolTest, ComputesEveryItemAndBatchesConcurrentOnes) {
  SquareRunner::Shared shared;
  auto pool = MakePool(Options(1, 8, 200000), &shared);
  std::vector<Result> results(8);
  for (int i = 0; i < 8; ++i) ASSERT_TRUE(pool->Submit(MakeItem(i, &results[i])).ok());
  for (int i = 0; i < 8; ++i) {
    absl::StatusOr<int> r = results[i].future.get();
    ASSERT_TRUE(r.ok());
    EXPECT_EQ(*r, i * i);
  }
  absl::MutexLock lock(&shared.mu);
  // A full batch of 8 is ready at once, without waiting for the 200 ms delay.
  EXPECT_EQ(shared.batch_sizes, std::vector<size_t>{8});
}

TEST(WorkerPoolTest, FullQueueAnswersUnavailableAtOnce) {
  SquareRunner::Shared shared;
  absl::Notification gate;
  shared.gate = &gate;
  auto pool = MakePool(Options(1, 1, 0, /*max_queue=*/2), &shared);
  std::vector<Result> results(4);
  ASSERT_TRUE(pool->Submit(MakeItem(1, &results[0])).ok());
  // Wait until the worker holds item 0, so the queue is empty again.
  while (pool->QueueDepth() != 0) absl::SleepFor(absl::Milliseconds(1));
  ASSERT_TRUE(pool->Submit(MakeItem(2, &results[1])).ok());
  ASSERT_TRUE(pool->Submit(MakeItem(3, &results[2])).ok());
  absl::Status full = pool->Submit(MakeItem(4, &results[3]));
  EXPECT_EQ(full.code(), absl::StatusCode::kUnavailable);
  gate.Notify();
  for (int i = 0; i < 3; ++i) EXPECT_TRUE(results[i].future.get().ok());
}

// Counts the queue waits reported per class.
class WaitCounter final : public PoolObserver {
 public:
  void OnQueueWait(const std::string&, Priority priority, absl::Duration) override {
    absl::MutexLock lock(&mu_);
    ++waits_[int(priority)];
  }
  int waits(Priority priority) {
    absl::MutexLock lock(&mu_);
    return waits_[int(priority)];
  }

 private:
  absl::Mutex mu_;
  int waits_[kPriorityClasses] ABSL_GUARDED_BY(mu_) = {};
};

TEST(WorkerPoolTest, AHighItemQueuedBehindNormalOnesRunsNext) {
  SquareRunner::Shared shared;
  absl::Notification gate;
  shared.gate = &gate;
  WaitCounter waits;
  auto pool = MakePool(Options(1, 1, 0), &shared, &waits);
  std::vector<Result> results(5);
  ASSERT_TRUE(pool->Submit(MakeItem(1, &results[0])).ok());
  // Wait until the worker holds item 1, so the rest queue behind it.
  while (pool->QueueDepth() != 0) absl::SleepFor(absl::Milliseconds(1));
  for (int i = 1; i < 4; ++i) {
    Pool::Item item = MakeItem(i + 1, &results[i]);
    item.flow = Flow{"bulk", Priority::kNormal};
    ASSERT_TRUE(pool->Submit(std::move(item)).ok());
  }
  Pool::Item urgent = MakeItem(5, &results[4]);
  urgent.flow = Flow{"operator", Priority::kHigh};
  ASSERT_TRUE(pool->Submit(std::move(urgent)).ok());
  gate.Notify();
  for (Result& r : results) EXPECT_TRUE(r.future.get().ok());
  {
    absl::MutexLock lock(&shared.mu);
    EXPECT_EQ(shared.inputs, (std::vector<int>{1, 5, 2, 3, 4}));
  }
  EXPECT_EQ(waits.waits(Priority::kHigh), 1);
  EXPECT_EQ(waits.waits(Priority::kNormal), 4);
}

TEST(WorkerPoolTest, ExpiredAndCancelledItemsAreNeverComputed) {
  SquareRunner::Shared shared;
  absl::Notification gate;
  shared.gate = &gate;
  FakeClock clock;
  auto pool = MakePool(Options(1, 1, 0, 64, &clock), &shared);
  Result blocker, expired, cancelled;
  ASSERT_TRUE(pool->Submit(MakeItem(1, &blocker)).ok());
  Pool::Item e = MakeItem(2, &expired);
  e.deadline = clock.Now() + absl::Milliseconds(20);
  ASSERT_TRUE(pool->Submit(std::move(e)).ok());
  Pool::Item c = MakeItem(3, &cancelled);
  std::atomic<bool> cancel{false};
  c.is_cancelled = [&cancel] { return cancel.load(); };
  ASSERT_TRUE(pool->Submit(std::move(c)).ok());
  clock.Advance(absl::Milliseconds(40));
  cancel = true;
  gate.Notify();
  EXPECT_TRUE(blocker.future.get().ok());
  EXPECT_EQ(expired.future.get().status().code(), absl::StatusCode::kDeadlineExceeded);
  EXPECT_EQ(cancelled.future.get().status().code(), absl::StatusCode::kCancelled);
  EXPECT_EQ(shared.computed.load(), 1);
}

TEST(WorkerPoolTest, APartialBatchRunsOnceItsDelayHasPassedOnTheClock) {
  SquareRunner::Shared shared;
  FakeClock clock;
  // Ten seconds of batching delay: only the fake clock can make it pass here.
  auto pool = MakePool(Options(1, 8, 10'000'000, 64, &clock), &shared);
  std::vector<Result> results(2);
  for (int i = 0; i < 2; ++i) ASSERT_TRUE(pool->Submit(MakeItem(i + 2, &results[i])).ok());
  EXPECT_EQ(pool->QueueDepth(), 2u);
  clock.Advance(absl::Seconds(10));
  EXPECT_EQ(*results[0].future.get(), 4);
  EXPECT_EQ(*results[1].future.get(), 9);
  absl::MutexLock lock(&shared.mu);
  EXPECT_EQ(shared.batch_sizes, std::vector<size_t>{2});
}

TEST(WorkerPoolTest, AThrowingRunnerFailsOnlyItsBatch) {
  SquareRunner::Shared shared;
  auto pool = MakePool(Options(1, 1, 0), &shared);
  Result bad, good;
  ASSERT_TRUE(pool->Submit(MakeItem(-1, &bad)).ok());
  absl::StatusOr<int> r = bad.future.get();
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInternal);
  EXPECT_NE(r.status().message().find("negative input"), absl::string_view::npos);
  ASSERT_TRUE(pool->Submit(MakeItem(5, &good)).ok());
  EXPECT_EQ(*good.future.get(), 25);
}

TEST(WorkerPoolTest, ShutdownFinishesQueuedItemsThenRefuses) {
  SquareRunner::Shared shared;
  auto pool = MakePool(Options(2, 4, 1000000), &shared);
  std::vector<Result> results(3);
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(pool->Submit(MakeItem(i + 1, &results[i])).ok());
  pool->Shutdown();  // does not wait the 1 s delay
  for (int i = 0; i < 3; ++i) EXPECT_EQ(*results[i].future.get(), (i + 1) * (i + 1));
  Result late;
  EXPECT_EQ(pool->Submit(MakeItem(9, &late)).code(), absl::StatusCode::kUnavailable);
}

TEST(WorkerPoolTest, RunnerFactoryErrorFailsCreate) {
  auto pool = Pool::Create(Options(2, 1, 0), [](int i) -> absl::StatusOr<std::unique_ptr<Pool::Runner>> {
    if (i == 1) return absl::InternalError("no model");
    return absl::InternalError("no model either");
  });
  EXPECT_EQ(pool.status().code(), absl::StatusCode::kInternal);
}

TEST(WorkerPoolTest, RejectsInvalidOptions) {
  auto factory = [](int) -> absl::StatusOr<std::unique_ptr<Pool::Runner>> { return nullptr; };
  EXPECT_EQ(Pool::Create(Options(0, 1, 0), factory).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(Pool::Create(Options(1, 0, 0), factory).status().code(),
            absl::StatusCode::kInvalidArgument);
}

}  // namespace
TEST(WorkerPoolTest, BatchesAreCutToTheMemoryBudgetAndReserveItWhileComputing) {
  SquareRunner::Shared shared;
  absl::Notification gate;
  shared.gate = &gate;
  FakeClock clock;
  MemoryBudget memory(100);
  WorkerPoolOptions options = Options(1, 8, 10'000'000, 64, &clock);
  options.memory = &memory;
  auto pool = MakePool(options, &shared);
  std::vector<Result> results(5);
  for (int i = 0; i < 5; ++i) {
    Pool::Item item = MakeItem(i, &results[i]);
    item.memory_bytes = 40;
    ASSERT_TRUE(pool->Submit(std::move(item)).ok());
  }
  // Two items of 40 fill the budget: that batch runs without the delay and
  // holds its 80 bytes while it computes.
  while (memory.in_use() != 80) std::this_thread::yield();
  gate.Notify();
  clock.Advance(absl::Seconds(10));  // the last, partial batch
  for (int i = 0; i < 5; ++i) EXPECT_EQ(*results[i].future.get(), i * i);
  EXPECT_EQ(memory.peak_in_use(), 80);
  pool->Shutdown();
  EXPECT_EQ(memory.in_use(), 0);
  absl::MutexLock lock(&shared.mu);
  EXPECT_EQ(shared.batch_sizes, (std::vector<size_t>{2, 2, 1}));
}

TEST(WorkerPoolTest, ABatchWaitsForMemoryHeldElsewhereAndDroppedItemsGiveTheirsBack) {
  SquareRunner::Shared shared;
  FakeClock clock;
  MemoryBudget memory(100);
  WorkerPoolOptions options = Options(1, 1, 0, 64, &clock);
  options.memory = &memory;
  auto pool = MakePool(options, &shared);
  // Another stage holds most of the room.
  MemoryReservation held = memory.Reserve(70);
  Result waiting, expired;
  Pool::Item item = MakeItem(3, &waiting);
  item.memory_bytes = 60;
  ASSERT_TRUE(pool->Submit(std::move(item)).ok());
  while (memory.waiting() != 1) std::this_thread::yield();
  EXPECT_EQ(shared.computed.load(), 0);
  held.Release();
  EXPECT_EQ(*waiting.future.get(), 9);
  // An item whose deadline passes while it waits for memory is not computed.
  held = memory.Reserve(70);
  Pool::Item late = MakeItem(4, &expired);
  late.memory_bytes = 60;
  late.deadline = clock.Now() + absl::Seconds(1);
  ASSERT_TRUE(pool->Submit(std::move(late)).ok());
  while (memory.waiting() != 1) std::this_thread::yield();
  clock.Advance(absl::Seconds(2));
  held.Release();
  EXPECT_EQ(expired.future.get().status().code(), absl::StatusCode::kDeadlineExceeded);
  EXPECT_EQ(shared.computed.load(), 1);
  pool->Shutdown();
  EXPECT_EQ(memory.in_use(), 0);
}

}  // namespace depth::server
