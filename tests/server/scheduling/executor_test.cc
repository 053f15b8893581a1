#include "server/scheduling/executor.h"

#include <gtest/gtest.h>

#include <atomic>
#include <memory>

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
                        }).ok());
    running.WaitForNotification();
    ASSERT_TRUE(executor->TrySchedule([&] { ++ran; }).ok());
    ASSERT_TRUE(executor->TrySchedule([&] { ++ran; }).ok());
    const absl::Status refused = executor->TrySchedule([&] { ran += 100; });
    EXPECT_EQ(refused.code(), absl::StatusCode::kUnavailable) << refused;
    EXPECT_NE(refused.message().find("2 requests wait"), absl::string_view::npos) << refused;
    executor->Schedule([&] { ++ran; });  // a completion: never refused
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
                      }).ok());
  running.WaitForNotification();
  ASSERT_TRUE(executor->TrySchedule([&] { second_ran.Notify(); }).ok());
  EXPECT_FALSE(executor->TrySchedule([] {}).ok());
  release.Notify();
  second_ran.WaitForNotification();
  // The queue has drained: there is room again.
  EXPECT_TRUE(executor->TrySchedule([] {}).ok());
}

}  // namespace
}  // namespace depth::server
