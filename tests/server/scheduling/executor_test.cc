#include "server/scheduling/executor.h"

#include <gtest/gtest.h>

#include <atomic>
#include <memory>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "absl/synchronization/notification.h"

namespace depth::server {
namespace {

std::unique_ptr<ThreadPoolExecutor> MakeExecutor(int threads, size_t max_queued) {
  auto executor = ThreadPoolExecutor::Create({threads, max_queued});
  EXPECT_TRUE(executor.ok()) << executor.status();
  return std::move(*executor);
}

TEST(ThreadPoolExecutorTest, BadOptionsAreRefused) {
  EXPECT_EQ(ThreadPoolExecutor::Create({0, 4}).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ThreadPoolExecutor::Create({1, 0}).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(ThreadPoolExecutorTest, NewWorkBeyondTheBoundIsRefusedButCompletionsAreTaken) {
  std::atomic<int> ran{0};
  absl::Notification release, running;
  {
    auto executor = MakeExecutor(1, 2);
    // The only thread is held, so what follows waits in the queue.
    ASSERT_TRUE(executor->TrySchedule([&] {
                          running.Notify();
                          release.WaitForNotification();
                          ++ran;
                        }, Flow{}).ok());
    running.WaitForNotification();
    ASSERT_TRUE(executor->TrySchedule([&] { ++ran; }, Flow{}).ok());
    ASSERT_TRUE(executor->TrySchedule([&] { ++ran; }, Flow{}).ok());
    const absl::Status refused = executor->TrySchedule([&] { ran += 100; }, Flow{});
    EXPECT_EQ(refused.code(), absl::StatusCode::kUnavailable) << refused;
    EXPECT_NE(refused.message().find("2 requests wait"), absl::string_view::npos) << refused;
    executor->Schedule([&] { ++ran; }, Flow{});  // a completion: never refused
    release.Notify();
  }  // destruction runs everything queued, then joins
  EXPECT_EQ(ran.load(), 4);
}

TEST(ThreadPoolExecutorTest, TheBoundCountsWaitingTasksOnly) {
  auto executor = MakeExecutor(1, 1);
  absl::Notification release, running, second_ran;
  ASSERT_TRUE(executor->TrySchedule([&] {
                        running.Notify();
                        release.WaitForNotification();
                      }, Flow{}).ok());
  running.WaitForNotification();
  ASSERT_TRUE(executor->TrySchedule([&] { second_ran.Notify(); }, Flow{}).ok());
  EXPECT_FALSE(executor->TrySchedule([] {}, Flow{}).ok());
  release.Notify();
  second_ran.WaitForNotification();
  // The queue has drained: there is room again.
  EXPECT_TRUE(executor->TrySchedule([] {}, Flow{}).ok());
}

// The decodes of one caller's flood do not delay another caller's frame
// (the flood has just had its turn), and a higher class goes first.
TEST(ThreadPoolExecutorTest, WaitingTasksRunFairlyBetweenFlowsAndByClass) {
  absl::Mutex mu;
  std::vector<std::string> order;
  const auto task = [&](std::string name) {
    return [&mu, &order, name] {
      absl::MutexLock lock(&mu);
      order.push_back(name);
    };
  };
  absl::Notification release, running;
  {
    auto executor = MakeExecutor(1, 16);
    ASSERT_TRUE(executor->TrySchedule([&] {
                          running.Notify();
                          release.WaitForNotification();
                        }, Flow{"flood"}).ok());
    running.WaitForNotification();
    for (int i = 0; i < 3; ++i) {
      ASSERT_TRUE(executor->TrySchedule(task(absl::StrCat("flood", i)), Flow{"flood"}).ok());
    }
    ASSERT_TRUE(executor->TrySchedule(task("robot"), Flow{"robot"}).ok());
    executor->Schedule(task("bulk"), Flow{"bulk", Priority::kBackground});
    executor->Schedule(task("operator"), Flow{"operator", Priority::kHigh});
    release.Notify();
  }
  EXPECT_EQ(order, (std::vector<std::string>{"operator", "robot", "flood0", "flood1", "flood2",
                                             "bulk"}));
}

}  // namespace
}  // namespace depth::server
