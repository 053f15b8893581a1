// Runs short CPU tasks (request decoding, response completion) off the
// threads that must never block: gRPC's reactions and the compute workers.
//
// Two ways in: TrySchedule for new work (a call's decoding), refused once
// max_queued tasks wait, so a flood of large requests cannot queue without
// limit; Schedule for the completion of work already admitted, always taken
// (the pipeline's queues bound how much of it there can be). Neither blocks.
// Every task taken runs exactly once, also those still queued when the
// executor is destroyed. Waiting tasks run in batch_queue.h's order of their
// flows: strict between classes, fair between flows, so one caller's flood of
// decodes does not delay another caller's frame.
#ifndef DEPTH_SERVER_SCHEDULING_EXECUTOR_H_
#define DEPTH_SERVER_SCHEDULING_EXECUTOR_H_

#include <cstddef>
#include <functional>
#include <memory>
#include <thread>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "server/scheduling/batch_queue.h"
#include "server/scheduling/flow.h"

namespace depth::server {

class Executor {
 public:
  virtual ~Executor() = default;
  // UNAVAILABLE (retryable: the load is transient, another replica may have
  // room) when the queue is full; the task is then dropped unrun.
  virtual absl::Status TrySchedule(std::function<void()> task, const Flow& flow) = 0;
  // Always taken.
  virtual void Schedule(std::function<void()> task, const Flow& flow) = 0;
};

class ThreadPoolExecutor final : public Executor {
 public:
  struct Options {
    // Threads running tasks; INVALID_ARGUMENT below 1.
    int threads = 2;
    // Tasks waiting (not yet running) beyond which TrySchedule refuses;
    // INVALID_ARGUMENT below 1. A waiting decode holds its request message.
    size_t max_queued = 64;
  };
  static absl::StatusOr<std::unique_ptr<ThreadPoolExecutor>> Create(const Options& options);
  // Runs what is queued, then joins the threads.
  ~ThreadPoolExecutor() override;

  absl::Status TrySchedule(std::function<void()> task, const Flow& flow) override;
  void Schedule(std::function<void()> task, const Flow& flow) override;

 private:
  explicit ThreadPoolExecutor(const Options& options);
  void Loop();

  const size_t max_queued_;
  absl::Mutex mu_;
  // Tasks are ready at once: one per batch, no delay, no bound of its own.
  BatchQueue<std::function<void()>> tasks_ ABSL_GUARDED_BY(mu_);
  bool stopping_ ABSL_GUARDED_BY(mu_) = false;
  std::vector<std::thread> threads_;
};

}  // namespace depth::server

#endif  // DEPTH_SERVER_SCHEDULING_EXECUTOR_H_
