// Deadline-aware refinement. An iterative engine (Stereo Anywhere) has a fixed
// cost per batch (encoders, volumes, upsampling) and a cost per refinement
// iteration, both depending on input size and batch size. IterationCostModel
// keeps running estimates of them; RunWithinBudget runs as many iterations as
// fit before a deadline, between a minimum and the requested count.
//
// A batch obeys the tightest deadline of its requests: all pairs of a batch
// run the same iterations, so a request with a generous budget that shares a
// batch with a tight one gets the tight one's count (and budget_cut set).
#ifndef DEPTH_SERVER_ENGINES_ITERATION_BUDGET_H_
#define DEPTH_SERVER_ENGINES_ITERATION_BUDGET_H_

#include <functional>
#include <optional>

#include "absl/base/thread_annotations.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "server/base/clock.h"
#include "server/base/lru_cache.h"
#include "server/base/resolution_key.h"

namespace depth::server {

struct IterationCost {
  absl::Duration prepare;        // before the first iteration
  absl::Duration per_iteration;  // one refinement iteration
  absl::Duration finish;         // upsampling and outputs

  absl::Duration For(int iterations) const { return prepare + finish + per_iteration * iterations; }
};

// Running estimates per (width, height, batch size). Thread-safe: shared by
// an engine's workers and by the pipeline's admission check.
class IterationCostModel {
 public:
  struct Options {
    // Weight of a new observation in the running mean (1 = last one only).
    double smoothing = 0.3;
    // Resolutions remembered; the least recently used is forgotten beyond it.
    size_t capacity = 32;
  };

  IterationCostModel() : IterationCostModel(Options{}) {}
  explicit IterationCostModel(const Options& options);

  // Empty until each stage of the key has been observed twice: the first
  // sample of a stage is discarded, since the first run at a size also pays
  // for one-time set-up (kernel and primitive selection, workspaces) that
  // later runs do not.
  std::optional<IterationCost> Estimate(const ResolutionKey& key) const;

  void ObservePrepare(const ResolutionKey& key, absl::Duration d) { Observe(key, &IterationCost::prepare, d); }
  void ObserveIteration(const ResolutionKey& key, absl::Duration d) {
    Observe(key, &IterationCost::per_iteration, d);
  }
  void ObserveFinish(const ResolutionKey& key, absl::Duration d) { Observe(key, &IterationCost::finish, d); }

 private:
  struct Entry {
    IterationCost cost;
    // Samples observed per stage, the discarded first one included.
    int prepare_samples = 0, iteration_samples = 0, finish_samples = 0;
  };
  using CostCache = LruCache<ResolutionKey, Entry>;
  void Observe(const ResolutionKey& key, absl::Duration IterationCost::*field, absl::Duration d);

  const double smoothing_;
  mutable absl::Mutex mu_;
  mutable CostCache entries_ ABSL_GUARDED_BY(mu_);
};

// The stages of one iterative inference. prepare and finish return once
// their work is done; iterate_once may return as soon as its work is queued
// (a GPU stream), and wait then blocks until everything queued is done.
struct IterativeStages {
  std::function<void()> prepare;
  std::function<void()> iterate_once;
  std::function<void()> finish;
  // Empty: iterate_once is synchronous.
  std::function<void()> wait;
};

struct BudgetedRun {
  int iterations = 0;
  bool cut = false;  // fewer than requested because of the deadline
};

// Runs prepare, then iterations while they and finish still fit before
// `deadline` (always at least `minimum`, at most `requested`), then finish;
// records every stage's duration in `model`. Without an estimate yet, the
// stage durations measured in this very run stand in. Iterations are queued
// in runs of up to `sync_every` (>= 1) between waits, each run only as long
// as what still fits, so that a device is not drained after every one: the
// run's mean is the per-iteration sample.
BudgetedRun RunWithinBudget(IterationCostModel& model, const ResolutionKey& key,
                            absl::Time deadline, int requested, int minimum,
                            const IterativeStages& stages, const Clock& clock,
                            int sync_every = 1);

}  // namespace depth::server

#endif  // DEPTH_SERVER_ENGINES_ITERATION_BUDGET_H_
