#include "server/engines/iteration_budget.h"

#include <algorithm>

namespace depth::server {
IterationCostModel::IterationCostModel(const Options& options)
    : smoothing_(std::clamp(options.smoothing, 0.01, 1.0)),
      entries_([&] {
        CostCache::Options cache;
        cache.max_entries = options.capacity;
        return cache;
      }()) {}

std::optional<IterationCost> IterationCostModel::Estimate(const ResolutionKey& key) const {
  absl::MutexLock lock(&mu_);
  // A lookup never inserts: unseen sizes must not evict the learned ones.
  const Entry* e = entries_.Find(key);
  if (e == nullptr || e->prepare_samples < 2 || e->iteration_samples < 2 ||
      e->finish_samples < 2) {
    return std::nullopt;
  }
  return e->cost;
}

void IterationCostModel::Observe(const ResolutionKey& key, absl::Duration IterationCost::*field,
                                 absl::Duration d) {
  absl::MutexLock lock(&mu_);
  Entry& e = entries_.GetOrCreate(key, [] { return Entry{}; });
  int& samples = field == &IterationCost::prepare  ? e.prepare_samples
                 : field == &IterationCost::finish ? e.finish_samples
                                                   : e.iteration_samples;
  // The first sample is discarded (see Estimate), the second starts the mean.
  if (samples == 1) {
    e.cost.*field = d;
  } else if (samples > 1) {
    e.cost.*field = (1 - smoothing_) * (e.cost.*field) + smoothing_ * d;
  }
  ++samples;
}

BudgetedRun RunWithinBudget(IterationCostModel& model, const ResolutionKey& key,
                            absl::Time deadline, int requested, int minimum,
                            const IterativeStages& stages, const Clock& clock) {
  const std::optional<IterationCost> prior = model.Estimate(key);
  absl::Time t = clock.Now();
  stages.prepare();
  absl::Time now = clock.Now();
  model.ObservePrepare(key, now - t);

  BudgetedRun run;
  absl::Duration per_iteration = prior ? prior->per_iteration : absl::ZeroDuration();
  const absl::Duration finish = prior ? prior->finish : absl::ZeroDuration();
  while (run.iterations < requested) {
    if (run.iterations >= minimum && now + per_iteration + finish > deadline) {
      run.cut = true;
      break;
    }
    t = now;
    stages.iterate_once();
    now = clock.Now();
    model.ObserveIteration(key, now - t);
    const std::optional<IterationCost> estimate = model.Estimate(key);
    per_iteration = estimate ? estimate->per_iteration : now - t;
    ++run.iterations;
  }
  stages.finish();
  model.ObserveFinish(key, clock.Now() - now);
  return run;
}

}  // namespace depth::server
