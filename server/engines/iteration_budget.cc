#include "server/engines/iteration_budget.h"

#include <algorithm>
#include <cmath>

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
                            const IterativeStages& stages, const Clock& clock, int sync_every) {
  sync_every = std::max(1, sync_every);
  const std::optional<IterationCost> prior = model.Estimate(key);
  absl::Time t = clock.Now();
  stages.prepare();
  absl::Time now = clock.Now();
  model.ObservePrepare(key, now - t);

  BudgetedRun run;
  absl::Duration per_iteration = prior ? prior->per_iteration : absl::ZeroDuration();
  const absl::Duration finish = prior ? prior->finish : absl::ZeroDuration();
  while (run.iterations < requested) {
    // The iterations below the minimum run whatever the deadline; beyond it,
    // only those that fit before it with finish.
    const int owed = std::max(0, minimum - run.iterations);
    int fitting = requested - run.iterations;
    const absl::Duration left = deadline - now - finish;
    if (left < absl::ZeroDuration()) {
      fitting = 0;
    } else if (per_iteration > absl::ZeroDuration() && deadline != absl::InfiniteFuture()) {
      fitting = int(std::min<double>(fitting, std::floor(absl::FDivDuration(left, per_iteration))));
    }
    const int chunk = std::min({sync_every, requested - run.iterations, std::max(owed, fitting)});
    if (chunk < 1) {
      run.cut = true;
      break;
    }
    t = now;
    for (int i = 0; i < chunk; ++i) stages.iterate_once();
    if (stages.wait) stages.wait();
    now = clock.Now();
    const absl::Duration mean = (now - t) / chunk;
    model.ObserveIteration(key, mean);
    const std::optional<IterationCost> estimate = model.Estimate(key);
    per_iteration = estimate ? estimate->per_iteration : mean;
    run.iterations += chunk;
  }
  stages.finish();
  model.ObserveFinish(key, clock.Now() - now);
  return run;
}

}  // namespace depth::server
