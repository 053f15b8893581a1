#include "server/engines/iteration_budget.h"

#include <gtest/gtest.h>

namespace depth::server {
namespace {

// Its clock advances only when a fake stage runs.
struct FakeEngine {
  FakeClock clock;
  absl::Duration prepare = absl::Milliseconds(100);
  absl::Duration per_iteration = absl::Milliseconds(10);
  absl::Duration finish = absl::Milliseconds(20);
  int iterations_done = 0;

  IterativeStages Stages() {
    return {[this] { clock.Advance(prepare); },
            [this] {
              clock.Advance(per_iteration);
              ++iterations_done;
            },
            [this] { clock.Advance(finish); }};
  }
};

const ResolutionKey kKey{320, 240, 1};

// A device: iterations queue their time, which passes on the clock only when
// the host waits for them.
struct FakeDevice {
  FakeClock clock;
  absl::Duration per_iteration = absl::Milliseconds(10);
  absl::Duration queued;
  int iterations_queued = 0;
  int waits = 0;

  IterativeStages Stages() {
    return {[this] { clock.Advance(absl::Milliseconds(100)); },
            [this] {
              queued += per_iteration;
              ++iterations_queued;
            },
            [this] { clock.Advance(absl::Milliseconds(20)); },
            [this] {
              clock.Advance(queued);
              queued = absl::ZeroDuration();
              ++waits;
            }};
  }
};

TEST(IterationBudgetTest, GenerousBudgetRunsTheRequestedCount) {
  IterationCostModel model;
  FakeEngine engine;
  const BudgetedRun run = RunWithinBudget(model, kKey, engine.clock.Now() + absl::Seconds(10), 32, 4,
                                          engine.Stages(), engine.clock);
  EXPECT_EQ(run.iterations, 32);
  EXPECT_FALSE(run.cut);
  EXPECT_EQ(engine.iterations_done, 32);
}

TEST(IterationBudgetTest, TightBudgetRunsWhatFitsAndNeverBelowTheMinimum) {
  IterationCostModel model;
  FakeEngine engine;
  // Learn the costs: the first run's samples are discarded, the second's kept.
  for (int i = 0; i < 2; ++i) {
    RunWithinBudget(model, kKey, absl::InfiniteFuture(), 8, 4, engine.Stages(), engine.clock);
  }
  // 100 ms prepare + 20 ms finish leave 80 ms: 8 iterations of 10 ms.
  engine.iterations_done = 0;
  BudgetedRun run = RunWithinBudget(model, kKey, engine.clock.Now() + absl::Milliseconds(200), 32,
                                    4, engine.Stages(), engine.clock);
  EXPECT_EQ(run.iterations, 8);
  EXPECT_TRUE(run.cut);
  // A budget below the fixed cost still gets the minimum.
  run = RunWithinBudget(model, kKey, engine.clock.Now() + absl::Milliseconds(50), 32, 4,
                        engine.Stages(), engine.clock);
  EXPECT_EQ(run.iterations, 4);
  EXPECT_TRUE(run.cut);
}

TEST(IterationBudgetTest, LookingUpUnseenSizesKeepsTheLearnedCosts) {
  IterationCostModel model;  // remembers 32 sizes
  FakeEngine engine;
  for (int i = 0; i < 2; ++i) {
    RunWithinBudget(model, kKey, engine.clock.Now() + absl::Seconds(10), 4, 1, engine.Stages(),
                    engine.clock);
  }
  ASSERT_TRUE(model.Estimate(kKey).has_value());
  for (int i = 0; i < 40; ++i) EXPECT_FALSE(model.Estimate({64 + 8 * i, 48, 1}).has_value());
  EXPECT_TRUE(model.Estimate(kKey).has_value());
}

TEST(IterationBudgetTest, TheFirstRunAtASizeDoesNotEnterTheEstimate) {
  IterationCostModel model;
  FakeEngine engine;
  // The first run pays for one-time set-up in every stage.
  engine.prepare = absl::Milliseconds(900);
  engine.per_iteration = absl::Milliseconds(300);
  engine.finish = absl::Milliseconds(500);
  RunWithinBudget(model, kKey, absl::InfiniteFuture(), 1, 1, engine.Stages(), engine.clock);
  EXPECT_FALSE(model.Estimate(kKey).has_value());
  engine.prepare = absl::Milliseconds(100);
  engine.per_iteration = absl::Milliseconds(10);
  engine.finish = absl::Milliseconds(20);
  RunWithinBudget(model, kKey, absl::InfiniteFuture(), 4, 4, engine.Stages(), engine.clock);
  const std::optional<IterationCost> cost = model.Estimate(kKey);
  ASSERT_TRUE(cost.has_value());
  EXPECT_EQ(cost->prepare, absl::Milliseconds(100));
  EXPECT_EQ(cost->per_iteration, absl::Milliseconds(10));
  EXPECT_EQ(cost->finish, absl::Milliseconds(20));
}

TEST(IterationBudgetTest, QueuedIterationsWaitOncePerRunAndTimeTheRunsMean) {
  IterationCostModel model;
  FakeDevice device;
  const BudgetedRun run = RunWithinBudget(model, kKey, absl::InfiniteFuture(), 32, 4,
                                          device.Stages(), device.clock, /*sync_every=*/4);
  EXPECT_EQ(run.iterations, 32);
  EXPECT_FALSE(run.cut);
  EXPECT_EQ(device.iterations_queued, 32);
  EXPECT_EQ(device.waits, 8);
  // The first run's samples are discarded; the second learns 10 ms.
  RunWithinBudget(model, kKey, absl::InfiniteFuture(), 8, 4, device.Stages(), device.clock, 4);
  const std::optional<IterationCost> cost = model.Estimate(kKey);
  ASSERT_TRUE(cost.has_value());
  EXPECT_EQ(cost->per_iteration, absl::Milliseconds(10));
}

TEST(IterationBudgetTest, QueuedRunsShrinkToWhatStillFitsBeforeTheDeadline) {
  IterationCostModel model;
  FakeDevice device;
  for (int i = 0; i < 2; ++i) {
    RunWithinBudget(model, kKey, absl::InfiniteFuture(), 8, 4, device.Stages(), device.clock, 4);
  }
  // 100 ms prepare + 20 ms finish leave 75 ms: 7 iterations of 10 ms, queued
  // as 4 then 3, never 8.
  device.iterations_queued = device.waits = 0;
  BudgetedRun run = RunWithinBudget(model, kKey, device.clock.Now() + absl::Milliseconds(195),
                                    32, 1, device.Stages(), device.clock, 4);
  EXPECT_EQ(run.iterations, 7);
  EXPECT_TRUE(run.cut);
  EXPECT_EQ(device.iterations_queued, 7);
  EXPECT_EQ(device.waits, 2);
  // Below the minimum the whole run goes, the deadline notwithstanding.
  device.iterations_queued = 0;
  run = RunWithinBudget(model, kKey, device.clock.Now() + absl::Milliseconds(50), 32, 6,
                        device.Stages(), device.clock, 4);
  EXPECT_EQ(run.iterations, 6);
  EXPECT_TRUE(run.cut);
}

TEST(IterationBudgetTest, EstimateConvergesAndAdaptsToAChange) {
  IterationCostModel model;
  FakeEngine engine;
  EXPECT_FALSE(model.Estimate(kKey).has_value());
  for (int i = 0; i < 20; ++i) {
    RunWithinBudget(model, kKey, absl::InfiniteFuture(), 4, 4, engine.Stages(), engine.clock);
  }
  std::optional<IterationCost> cost = model.Estimate(kKey);
  ASSERT_TRUE(cost.has_value());
  EXPECT_EQ(cost->prepare, absl::Milliseconds(100));
  EXPECT_EQ(cost->per_iteration, absl::Milliseconds(10));
  EXPECT_EQ(cost->finish, absl::Milliseconds(20));
  EXPECT_EQ(cost->For(32), absl::Milliseconds(440));

  // The machine gets slower (another tenant): the estimate follows.
  engine.per_iteration = absl::Milliseconds(30);
  for (int i = 0; i < 10; ++i) {
    RunWithinBudget(model, kKey, absl::InfiniteFuture(), 4, 4, engine.Stages(), engine.clock);
  }
  cost = model.Estimate(kKey);
  EXPECT_NEAR(absl::ToDoubleMilliseconds(cost->per_iteration), 30.0, 0.5);
  // Other sizes keep their own estimate.
  EXPECT_FALSE(model.Estimate({640, 480, 1}).has_value());
  EXPECT_FALSE(model.Estimate({320, 240, 2}).has_value());
}

}  // namespace
}  // namespace depth::server
