#include "server/scheduling/idle_watch.h"

#include <gtest/gtest.h>

#include <atomic>
#include <thread>

namespace depth::server {
namespace {

// Real time for the watch's thread to act on an advance of the fake clock.
bool RunsReach(const IdleWatch& watch, uint64_t runs) {
  for (int i = 0; i < 5000 && watch.runs() < runs; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return watch.runs() >= runs;
}

struct Watched {
  FakeClock clock;
  std::atomic<int> actions{0};
  std::unique_ptr<IdleWatch> watch;

  explicit Watched(absl::Duration idle) {
    IdleWatch::Options options;
    options.idle = idle;
    options.on_idle = [this] { ++actions; };
    options.clock = &clock;
    watch = *IdleWatch::Create(options);
  }
};

TEST(IdleWatchTest, RunsOnceAfterWorkThenIdleTime) {
  Watched w(absl::Seconds(30));
  w.watch->Begin();
  w.watch->End();
  w.clock.Advance(absl::Seconds(29));
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_EQ(w.actions, 0);
  w.clock.Advance(absl::Seconds(1));
  ASSERT_TRUE(RunsReach(*w.watch, 1));
  // Idle on: nothing new to return.
  w.clock.Advance(absl::Hours(1));
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_EQ(w.actions, 1);
  w.watch->Begin();
  w.watch->End();
  w.clock.Advance(absl::Seconds(30));
  ASSERT_TRUE(RunsReach(*w.watch, 2));
  EXPECT_EQ(w.actions, 2);
}

TEST(IdleWatchTest, NeverRunsWhileWorkIsInFlightOrBeforeAnyWork) {
  Watched w(absl::Seconds(1));
  w.clock.Advance(absl::Hours(1));
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_EQ(w.actions, 0);
  w.watch->Begin();
  w.watch->Begin();
  w.watch->End();
  w.clock.Advance(absl::Hours(1));
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_EQ(w.actions, 0);
  w.watch->End();
  // The idle time counts from the last End.
  w.clock.Advance(absl::Milliseconds(999));
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_EQ(w.actions, 0);
  w.clock.Advance(absl::Milliseconds(1));
  EXPECT_TRUE(RunsReach(*w.watch, 1));
}

TEST(IdleWatchTest, BadOptionsAreRefused) {
  IdleWatch::Options options;
  options.on_idle = [] {};
  options.idle = absl::ZeroDuration();
  EXPECT_EQ(IdleWatch::Create(options).status().code(), absl::StatusCode::kInvalidArgument);
  options.idle = absl::Seconds(1);
  options.on_idle = nullptr;
  EXPECT_EQ(IdleWatch::Create(options).status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace depth::server
