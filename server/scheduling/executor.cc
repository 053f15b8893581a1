#include "server/scheduling/executor.h"

#include <utility>

#include "absl/strings/str_cat.h"

namespace depth::server {

absl::StatusOr<std::unique_ptr<ThreadPoolExecutor>> ThreadPoolExecutor::Create(
    const Options& options) {
  if (options.threads < 1) return absl::InvalidArgumentError("executor threads must be >= 1");
  if (options.max_queued < 1) return absl::InvalidArgumentError("executor max_queued must be >= 1");
  return std::unique_ptr<ThreadPoolExecutor>(new ThreadPoolExecutor(options));
}

ThreadPoolExecutor::ThreadPoolExecutor(const Options& options) : max_queued_(options.max_queued) {
  for (int i = 0; i < options.threads; ++i) threads_.emplace_back([this] { Loop(); });
}

ThreadPoolExecutor::~ThreadPoolExecutor() {
  {
    absl::MutexLock lock(&mu_);
    stopping_ = true;
  }
  for (std::thread& t : threads_) t.join();
}

absl::Status ThreadPoolExecutor::TrySchedule(std::function<void()> task) {
  absl::MutexLock lock(&mu_);
  if (tasks_.size() >= max_queued_) {
    return absl::UnavailableError(absl::StrCat(
        "the server is overloaded: ", tasks_.size(), " requests wait for decoding; retry"));
  }
  tasks_.push_back(std::move(task));
  return absl::OkStatus();
}

void ThreadPoolExecutor::Schedule(std::function<void()> task) {
  absl::MutexLock lock(&mu_);
  tasks_.push_back(std::move(task));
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
      task = std::move(tasks_.front());
      tasks_.pop_front();
    }
    task();
  }
}

}  // namespace depth::server
