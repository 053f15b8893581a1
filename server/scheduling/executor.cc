#include "server/scheduling/executor.h"

#include <limits>
#include <utility>

#include "absl/strings/str_cat.h"

namespace depth::server {
namespace {

BatchingOptions OneTaskAtOnce() {
  BatchingOptions options;
  options.max_batch_size = 1;
  options.max_queue_delay_us = 0;
  options.max_queue = std::numeric_limits<size_t>::max();
  return options;
}

// Every task is ready when pushed, so the queue's times do not matter.
const absl::Time kAnyTime = absl::UnixEpoch();

}  // namespace

absl::StatusOr<std::unique_ptr<ThreadPoolExecutor>> ThreadPoolExecutor::Create(
    const Options& options) {
  if (options.threads < 1) return absl::InvalidArgumentError("executor threads must be >= 1");
  if (options.max_queued < 1) return absl::InvalidArgumentError("executor max_queued must be >= 1");
  return std::unique_ptr<ThreadPoolExecutor>(new ThreadPoolExecutor(options));
}

ThreadPoolExecutor::ThreadPoolExecutor(const Options& options)
    : max_queued_(options.max_queued), tasks_(OneTaskAtOnce()) {
  for (int i = 0; i < options.threads; ++i) threads_.emplace_back([this] { Loop(); });
}

ThreadPoolExecutor::~ThreadPoolExecutor() {
  {
    absl::MutexLock lock(&mu_);
    stopping_ = true;
  }
  for (std::thread& t : threads_) t.join();
}

absl::Status ThreadPoolExecutor::TrySchedule(std::function<void()> task, const Flow& flow) {
  absl::MutexLock lock(&mu_);
  if (tasks_.size() >= max_queued_) {
    return absl::UnavailableError(absl::StrCat(
        "the server is overloaded: ", tasks_.size(), " requests wait for decoding; retry"));
  }
  return tasks_.Push(std::move(task), "", flow, kAnyTime);
}

void ThreadPoolExecutor::Schedule(std::function<void()> task, const Flow& flow) {
  absl::MutexLock lock(&mu_);
  // Cannot fail: the queue has no bound of its own.
  tasks_.Push(std::move(task), "", flow, kAnyTime).IgnoreError();
}

void ThreadPoolExecutor::Loop() {
  while (true) {
    std::function<void()> task;
    {
      absl::MutexLock lock(&mu_);
      const auto ready = [this]() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
        return stopping_ || !tasks_.empty();
      };
      mu_.Await(absl::Condition(&ready));
      if (tasks_.empty()) return;  // stopping, nothing left
      task = std::move(tasks_.PopAny()->front());
    }
    task();
  }
}

}  // namespace depth::server
