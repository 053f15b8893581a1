// The batching policy, as a plain data structure driven by explicit times so
// that its behaviour is deterministic under test. A queue holds tasks, each
// with a batch key: only tasks with equal keys (same resolution, compatible
// options) may share a batch. Not synchronised: the owning pool guards it.
//
// A batch is ready at time `now` when some key has max_batch_size tasks
// queued, or when the oldest task of a key has waited max_queue_delay_us; the
// key whose oldest task is oldest goes first, and within a key tasks keep
// their arrival order. With a cost per task and a cost cap (the memory budget:
// each task's estimated bytes) a batch also stops before the task that would
// take its total over the cap, and a key whose queued tasks already exceed
// the cap counts as full; a batch always holds at least one task.
#ifndef DEPTH_SERVER_SCHEDULING_BATCH_QUEUE_H_
#define DEPTH_SERVER_SCHEDULING_BATCH_QUEUE_H_

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <functional>
#include <list>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/time/time.h"

namespace depth::server {

struct BatchingOptions {
  // Largest number of tasks run together.
  size_t max_batch_size = 4;
  // Longest a task waits for companions before its batch runs anyway.
  int64_t max_queue_delay_us = 2000;
  // Tasks queued at once; beyond it Push fails with UNAVAILABLE (retryable).
  size_t max_queue = 64;
};

absl::Status ValidateBatchingOptions(const BatchingOptions& options);

template <typename Task>
class BatchQueue {
 public:
  using CostFn = std::function<int64_t(const Task&)>;

  // max_batch_cost <= 0 or an empty `cost`: batches are cut by count alone.
  explicit BatchQueue(const BatchingOptions& options, CostFn cost = nullptr,
                      int64_t max_batch_cost = 0)
      : options_(options), cost_(std::move(cost)), max_batch_cost_(max_batch_cost) {}

  // UNAVAILABLE when the queue already holds max_queue tasks.
  absl::Status Push(Task task, std::string batch_key, absl::Time now) {
    if (size_ >= options_.max_queue) {
      return absl::UnavailableError(absl::StrCat("queue full (", options_.max_queue,
                                                 " requests waiting); retry later"));
    }
    Group* group = FindGroup(batch_key);
    if (group == nullptr) {
      groups_.push_back(Group{std::move(batch_key), {}});
      group = &groups_.back();
    }
    group->entries.push_back(Entry{std::move(task), now});
    ++size_;
    return absl::OkStatus();
  }

  // The next batch that is ready at `now`, or nullopt.
  std::optional<std::vector<Task>> PopReady(absl::Time now) {
    auto ready = groups_.end();
    for (auto it = groups_.begin(); it != groups_.end(); ++it) {
      if (IsReady(*it, now) &&
          (ready == groups_.end() || it->entries.front().enqueued < ready->entries.front().enqueued)) {
        ready = it;
      }
    }
    if (ready == groups_.end()) return std::nullopt;
    return TakeBatch(ready);
  }

  // The oldest batch whatever its readiness (draining at shutdown).
  std::optional<std::vector<Task>> PopAny() {
    auto oldest = groups_.end();
    for (auto it = groups_.begin(); it != groups_.end(); ++it) {
      if (oldest == groups_.end() || it->entries.front().enqueued < oldest->entries.front().enqueued) {
        oldest = it;
      }
    }
    if (oldest == groups_.end()) return std::nullopt;
    return TakeBatch(oldest);
  }

  // When the earliest not-yet-ready batch becomes ready by waiting; nullopt
  // when the queue is empty.
  std::optional<absl::Time> NextReadyTime() const {
    std::optional<absl::Time> earliest;
    for (const Group& group : groups_) {
      const absl::Time t = group.entries.front().enqueued + Delay();
      if (!earliest || t < *earliest) earliest = t;
    }
    return earliest;
  }

  size_t size() const { return size_; }
  bool empty() const { return size_ == 0; }

 private:
  struct Entry {
    Task task;
    absl::Time enqueued;
  };
  struct Group {
    std::string key;
    std::deque<Entry> entries;  // never empty while the group exists
  };

  absl::Duration Delay() const { return absl::Microseconds(options_.max_queue_delay_us); }

  // How many of the group's first tasks one batch takes.
  size_t BatchCount(const Group& group) const {
    const size_t by_count = std::min(group.entries.size(), options_.max_batch_size);
    if (!cost_ || max_batch_cost_ <= 0) return by_count;
    int64_t total = 0;
    size_t n = 0;
    while (n < by_count) {
      total += cost_(group.entries[n].task);
      if (n > 0 && total > max_batch_cost_) break;
      ++n;
    }
    return n;
  }

  bool IsReady(const Group& group, absl::Time now) const {
    const size_t count = BatchCount(group);
    return count >= options_.max_batch_size || count < group.entries.size() ||
           now >= group.entries.front().enqueued + Delay();
  }

  Group* FindGroup(const std::string& key) {
    for (Group& group : groups_) {
      if (group.key == key) return &group;
    }
    return nullptr;
  }

  std::vector<Task> TakeBatch(typename std::list<Group>::iterator group) {
    std::vector<Task> batch;
    const size_t count = BatchCount(*group);
    while (batch.size() < count) {
      batch.push_back(std::move(group->entries.front().task));
      group->entries.pop_front();
    }
    size_ -= batch.size();
    if (group->entries.empty()) groups_.erase(group);
    return batch;
  }

  BatchingOptions options_;
  CostFn cost_;
  int64_t max_batch_cost_;
  std::list<Group> groups_;  // few keys at a time: a list scan is cheapest
  size_t size_ = 0;
};

}  // namespace depth::server

#endif  // DEPTH_SERVER_SCHEDULING_BATCH_QUEUE_H_
