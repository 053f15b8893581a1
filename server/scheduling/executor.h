// Runs short CPU tasks (request decoding) off the threads that must never
// block, such as gRPC's reactions. Schedule never blocks; every scheduled task
// runs exactly once, also those still queued when the executor is destroyed.
#ifndef DEPTH_SERVER_SCHEDULING_EXECUTOR_H_
#define DEPTH_SERVER_SCHEDULING_EXECUTOR_H_

#include <deque>
#include <functional>
#include <memory>
#include <thread>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"

namespace depth::server {

class Executor {
 public:
  virtual ~Executor() = default;
  virtual void Schedule(std::function<void()> task) = 0;
};

class ThreadPoolExecutor final : public Executor {
 public:
  struct Options {
    // Threads running tasks; INVALID_ARGUMENT below 1.
    int threads = 2;
  };
  static absl::StatusOr<std::unique_ptr<ThreadPoolExecutor>> Create(const Options& options);
  // Runs what is queued, then joins the threads.
  ~ThreadPoolExecutor() override;

  void Schedule(std::function<void()> task) override;

 private:
  explicit ThreadPoolExecutor(int threads);
  void Loop();

  absl::Mutex mu_;
  std::deque<std::function<void()>> tasks_ ABSL_GUARDED_BY(mu_);
  bool stopping_ ABSL_GUARDED_BY(mu_) = false;
  std::vector<std::thread> threads_;
};

}  // namespace depth::server

#endif  // DEPTH_SERVER_SCHEDULING_EXECUTOR_H_
