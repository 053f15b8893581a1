// A pool of worker threads fed by one dynamic batcher. Each worker owns a
// runner (an engine instance) made by the factory on that worker's thread, so
// runners are never shared between threads.
//
// Submit never blocks: it fails at once with UNAVAILABLE (retryable) when the
// queue is full or the pool is shutting down. Every accepted item's `done` is
// called exactly once, on a worker thread: with the result, with
// DEADLINE_EXCEEDED / CANCELLED when the item expired or was cancelled while
// queued (it is then never computed), or with the batch's error (a runner
// that throws fails only its batch, with INTERNAL).
//
// Batches are picked by batch_queue.h's policy: strict between the items'
// classes, fair between their flows.
//
// With a memory budget, a batch is cut so that its items' memory_bytes sum to
// at most the budget's capacity, and the worker reserves that sum before it
// computes (waiting, in arrival order, while other batches hold the room; the
// items behind it wait in the queue) and releases it before the callbacks.
#ifndef DEPTH_SERVER_SCHEDULING_WORKER_POOL_H_
#define DEPTH_SERVER_SCHEDULING_WORKER_POOL_H_

#include <exception>
#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "server/base/clock.h"
#include "server/scheduling/batch_queue.h"
#include "server/scheduling/flow.h"
#include "server/scheduling/memory_budget.h"

namespace depth::server {

// How long an item waited and how long its batch computed.
struct ItemTiming {
  double queue_ms = 0;
  double compute_ms = 0;
};

template <typename In, typename Out>
struct WorkItem {
  In input;
  // Items with different keys never share a batch.
  std::string batch_key;
  // Whose item it is: its class and fair share (batch_queue.h).
  Flow flow;
  absl::Time deadline = absl::InfiniteFuture();
  // Least compute time the item needs: it is dropped when its batch would
  // start later than deadline - min_compute.
  absl::Duration min_compute = absl::ZeroDuration();
  // Estimated peak bytes of computing this item (the engine's EstimatePeakBytes); a batch
  // reserves the sum of its items'.
  int64_t memory_bytes = 0;
  // Polled before compute; may be empty.
  std::function<bool()> is_cancelled;
  std::function<void(absl::StatusOr<Out>, const ItemTiming&)> done;
};

// Computes one batch; returns one output per input, in order.
template <typename In, typename Out>
class BatchRunner {
 public:
  virtual ~BatchRunner() = default;
  virtual absl::StatusOr<std::vector<Out>> Run(const std::vector<const In*>& batch) = 0;
};

// Observes a pool for metrics; every method may be called from any thread.
class PoolObserver {
 public:
  virtual ~PoolObserver() = default;
  virtual void OnBatch(const std::string& pool, size_t batch_size) {}
  virtual void OnQueueDepth(const std::string& pool, size_t depth) {}
  virtual void OnDropped(const std::string& pool, absl::StatusCode code) {}
  // How long an item of `priority` waited in the queue, computed or dropped.
  virtual void OnQueueWait(const std::string& pool, Priority priority, absl::Duration wait) {}
};

struct WorkerPoolOptions {
  // Name in metrics and server info ("vfm", "stereo").
  std::string name = "pool";
  // Worker threads, each with its own runner.
  int workers = 1;
  // Intra-op threads each worker asks its runner's library for.
  int threads_per_worker = 1;
  BatchingOptions batching;
  // Queue delays and deadlines are read from it; null = RealClock::Get().
  const Clock* clock = nullptr;
  // Batches reserve their items' memory_bytes here; null = no budget. May be
  // shared by several pools; must outlive the pool.
  MemoryBudget* memory = nullptr;
};

template <typename In, typename Out>
class WorkerPool {
 public:
  using Item = WorkItem<In, Out>;
  using Runner = BatchRunner<In, Out>;
  // Called once on each worker thread; an error there fails Create.
  using RunnerFactory = std::function<absl::StatusOr<std::unique_ptr<Runner>>(int worker_index)>;

  // Starts the workers and waits until each has made its runner.
  static absl::StatusOr<std::unique_ptr<WorkerPool>> Create(const WorkerPoolOptions& options,
                                                            RunnerFactory factory,
                                                            PoolObserver* observer = nullptr) {
    if (options.workers < 1) return absl::InvalidArgumentError(options.name + " workers must be >= 1");
    if (options.threads_per_worker < 1) {
      return absl::InvalidArgumentError(options.name + " threads_per_worker must be >= 1");
    }
    if (absl::Status s = ValidateBatchingOptions(options.batching); !s.ok()) {
      return absl::InvalidArgumentError(absl::StrCat(options.name, " ", s.message()));
    }
    std::unique_ptr<WorkerPool> pool(new WorkerPool(options, observer));
    if (absl::Status s = pool->Start(std::move(factory)); !s.ok()) return s;
    return pool;
  }

  ~WorkerPool() { Shutdown(); }

  absl::Status Submit(Item item) {
    absl::MutexLock lock(&mu_);
    if (stopping_) return absl::UnavailableError(options_.name + " pool is shutting down");
    const std::string key = item.batch_key;
    const Flow flow = item.flow;
    const absl::Time now = clock_.Now();
    if (absl::Status s = queue_.Push(Queued{std::move(item), now}, key, flow, now); !s.ok()) {
      return absl::UnavailableError(absl::StrCat(options_.name, " ", s.message()));
    }
    ReportDepth();
    work_changed_.Signal();
    return absl::OkStatus();
  }

  // Stops accepting, computes everything already queued, joins the workers.
  void Shutdown() {
    {
      absl::MutexLock lock(&mu_);
      stopping_ = true;
      work_changed_.SignalAll();
    }
    for (std::thread& t : threads_) {
      if (t.joinable()) t.join();
    }
  }

  size_t QueueDepth() const {
    absl::MutexLock lock(&mu_);
    return queue_.size();
  }

 private:
  struct Queued {
    Item item;
    absl::Time enqueued;
  };

  WorkerPool(const WorkerPoolOptions& options, PoolObserver* observer)
      : options_(options),
        clock_(options.clock ? *options.clock : RealClock::Get()),
        observer_(observer),
        queue_(options.batching,
               [](const Queued& q) { return q.item.memory_bytes; },
               options.memory ? options.memory->capacity() : 0) {}

  absl::Status Start(RunnerFactory factory) {
    std::vector<absl::Status> init(options_.workers);
    int started = 0;
    for (int i = 0; i < options_.workers; ++i) {
      threads_.emplace_back([this, i, &factory, &init, &started] {
        absl::StatusOr<std::unique_ptr<Runner>> runner = factory(i);
        {
          absl::MutexLock lock(&mu_);
          init[i] = runner.status();
          ++started;
        }
        if (runner.ok()) WorkLoop(**runner);
      });
    }
    {
      absl::MutexLock lock(&mu_);
      const auto all_started = [&started, this] { return started == options_.workers; };
      mu_.Await(absl::Condition(&all_started));
    }
    for (const absl::Status& s : init) {
      if (!s.ok()) {
        Shutdown();
        return s;
      }
    }
    return absl::OkStatus();
  }

  void WorkLoop(Runner& runner) {
    while (true) {
      std::vector<Queued> batch;
      {
        absl::MutexLock lock(&mu_);
        while (true) {
          if (stopping_) {
            auto any = queue_.PopAny();
            if (!any) return;
            batch = std::move(*any);
            break;
          }
          if (auto ready = queue_.PopReady(clock_.Now())) {
            batch = std::move(*ready);
            break;
          }
          // Woken by a push or shutdown, or when the oldest batch is due.
          const std::optional<absl::Time> next = queue_.NextReadyTime();
          clock_.WaitUntil(work_changed_, mu_, next.value_or(absl::InfiniteFuture()));
        }
        ReportDepth();
      }
      RunBatch(runner, batch);
    }
  }

  void RunBatch(Runner& runner, std::vector<Queued>& batch) {
    MemoryReservation reservation;
    if (options_.memory != nullptr) reservation = options_.memory->Reserve(MemoryOf(batch));
    const absl::Time start = clock_.Now();
    std::vector<Queued*> live;
    for (Queued& q : batch) {
      if (observer_) observer_->OnQueueWait(options_.name, q.item.flow.priority, start - q.enqueued);
      ItemTiming timing{absl::ToDoubleMilliseconds(start - q.enqueued), 0};
      if (q.item.is_cancelled && q.item.is_cancelled()) {
        Drop(q, absl::CancelledError("cancelled while queued"), timing);
      } else if (start >= q.item.deadline) {
        Drop(q, absl::DeadlineExceededError("deadline passed while queued"), timing);
      } else if (start + q.item.min_compute > q.item.deadline) {
        Drop(q, absl::DeadlineExceededError(
                    "the time left after queueing cannot cover the minimum iterations"),
             timing);
      } else {
        live.push_back(&q);
      }
    }
    if (live.empty()) return;
    if (live.size() < batch.size()) {
      int64_t live_bytes = 0;
      for (const Queued* q : live) live_bytes += q->item.memory_bytes;
      reservation.ShrinkTo(live_bytes);
    }
    std::vector<const In*> inputs;
    inputs.reserve(live.size());
    for (Queued* q : live) inputs.push_back(&q->item.input);
    if (observer_) observer_->OnBatch(options_.name, inputs.size());

    absl::StatusOr<std::vector<Out>> outputs;
    try {
      outputs = runner.Run(inputs);
    } catch (const std::exception& e) {
      outputs = absl::InternalError(absl::StrCat(options_.name, " worker failed: ", e.what()));
    }
    if (outputs.ok() && outputs->size() != live.size()) {
      outputs = absl::InternalError(options_.name + " runner returned a wrong number of results");
    }
    const absl::Time end = clock_.Now();
    // Before the callbacks: they may feed another pool that reserves its own.
    reservation.Release();
    for (size_t i = 0; i < live.size(); ++i) {
      ItemTiming timing{absl::ToDoubleMilliseconds(start - live[i]->enqueued),
                        absl::ToDoubleMilliseconds(end - start)};
      if (outputs.ok()) {
        live[i]->item.done(std::move((*outputs)[i]), timing);
      } else {
        live[i]->item.done(outputs.status(), timing);
      }
    }
  }

  static int64_t MemoryOf(const std::vector<Queued>& batch) {
    int64_t bytes = 0;
    for (const Queued& q : batch) bytes += q.item.memory_bytes;
    return bytes;
  }

  void Drop(Queued& q, absl::Status status, const ItemTiming& timing) {
    if (observer_) observer_->OnDropped(options_.name, status.code());
    q.item.done(std::move(status), timing);
  }

  void ReportDepth() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    if (observer_) observer_->OnQueueDepth(options_.name, queue_.size());
  }

  const WorkerPoolOptions options_;
  const Clock& clock_;
  PoolObserver* const observer_;
  mutable absl::Mutex mu_;
  BatchQueue<Queued> queue_ ABSL_GUARDED_BY(mu_);
  bool stopping_ ABSL_GUARDED_BY(mu_) = false;
  absl::CondVar work_changed_;
  std::vector<std::thread> threads_;
};

}  // namespace depth::server

#endif  // DEPTH_SERVER_SCHEDULING_WORKER_POOL_H_
