// The batching and fairness policy, as a plain data structure driven by
// explicit times so that its behaviour is deterministic under test. A queue
// holds tasks, each with a batch key (only tasks with equal keys, such as the
// same resolution and compatible options, may share a batch) and a Flow
// (flow.h). Not synchronised: the owning pool guards it. Push times must not
// decrease from one push to the next (the pool pushes under its lock).
//
// Classes are strict: only the highest class with queued tasks is served, so
// a task waits behind at most the batches already running for a task of a
// lower class (and at most max_queue_delay_us for companions of its own).
//
// Within a class, flows share by start-time fair queueing: a pushed task gets
// the start tag max(V, F) of its class, where F is the finish tag of its
// flow's previous queued task and V the largest start tag served so far, and
// moves its flow's finish tag to start + 1 / weight. The task with the
// smallest tag goes next (ties: the earliest pushed), batches take their key's
// tasks in tag order. A flow keeps its finish tag until V passes it (then it
// is forgotten), so a flow earns no credit while idle and keeps no debt
// beyond its last task; one flow alone is served in arrival order with the
// whole server (work conserving).
//
// A batch is ready at time `now` when its key has max_batch_size tasks
// queued, or when the oldest task of the key has waited max_queue_delay_us;
// of the ready keys of the class, the one holding the smallest tag goes
// first. With a cost per task and a cost cap (the memory budget: each task's
// estimated bytes) a batch also stops before the task that would take its
// total over the cap, and a key whose queued tasks already exceed the cap
// counts as full; a batch always holds at least one task.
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

#include "absl/container/flat_hash_map.h"
#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/time/time.h"
#include "server/scheduling/flow.h"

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

  // UNAVAILABLE when the queue already holds max_queue tasks (of any class).
  absl::Status Push(Task task, std::string batch_key, const Flow& flow, absl::Time now) {
    if (size_ >= options_.max_queue) {
      return absl::UnavailableError(absl::StrCat("queue full (", options_.max_queue,
                                                 " requests waiting); retry later"));
    }
    Class& c = classes_[int(flow.priority)];
    FlowState& state = c.flows[flow.id];
    const double start = std::max(c.virtual_time, state.finish);
    state.finish = start + 1.0 / (flow.weight > 0 ? flow.weight : 1.0);
    ++state.queued;
    Group* group = FindGroup(c, batch_key);
    if (group == nullptr) {
      c.groups.push_back(Group{std::move(batch_key), {}});
      group = &c.groups.back();
    }
    Entry entry{std::move(task), now, start, next_sequence_++, flow.id};
    // Entries stay sorted by (tag, sequence): the front goes first.
    auto at = std::upper_bound(group->entries.begin(), group->entries.end(), entry,
                               [](const Entry& a, const Entry& b) { return Before(a, b); });
    group->entries.insert(at, std::move(entry));
    ++c.size;
    ++size_;
    return absl::OkStatus();
  }
  // A task of the default flow (one NORMAL flow: arrival order).
  absl::Status Push(Task task, std::string batch_key, absl::Time now) {
    return Push(std::move(task), std::move(batch_key), Flow{}, now);
  }

  // The next batch that is ready at `now`, or nullopt.
  std::optional<std::vector<Task>> PopReady(absl::Time now) {
    Class* c = TopClass();
    if (c == nullptr) return std::nullopt;
    auto ready = c->groups.end();
    for (auto it = c->groups.begin(); it != c->groups.end(); ++it) {
      if (IsReady(*it, now) &&
          (ready == c->groups.end() || Before(it->entries.front(), ready->entries.front()))) {
        ready = it;
      }
    }
    if (ready == c->groups.end()) return std::nullopt;
    return TakeBatch(*c, ready);
  }

  // The next batch whatever its readiness (draining at shutdown).
  std::optional<std::vector<Task>> PopAny() {
    Class* c = TopClass();
    if (c == nullptr) return std::nullopt;
    auto first = c->groups.begin();
    for (auto it = c->groups.begin(); it != c->groups.end(); ++it) {
      if (Before(it->entries.front(), first->entries.front())) first = it;
    }
    return TakeBatch(*c, first);
  }

  // When the earliest not-yet-ready batch that may run next becomes ready
  // by waiting; nullopt when the queue is empty.
  std::optional<absl::Time> NextReadyTime() const {
    const Class* c = TopClass();
    if (c == nullptr) return std::nullopt;
    std::optional<absl::Time> earliest;
    for (const Group& group : c->groups) {
      const absl::Time t = Oldest(group) + Delay();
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
    double tag;  // start tag
    uint64_t sequence;
    std::string flow;
  };
  struct Group {
    std::string key;
    std::deque<Entry> entries;  // never empty while the group exists
  };
  struct FlowState {
    double finish = 0;
    size_t queued = 0;
  };
  struct Class {
    std::list<Group> groups;  // few keys at a time: a list scan is cheapest
    // Flows with queued tasks or a finish tag beyond virtual_time.
    absl::flat_hash_map<std::string, FlowState> flows;
    double virtual_time = 0;
    size_t size = 0;
  };

  static bool Before(const Entry& a, const Entry& b) {
    return a.tag != b.tag ? a.tag < b.tag : a.sequence < b.sequence;
  }

  absl::Duration Delay() const { return absl::Microseconds(options_.max_queue_delay_us); }

  Class* TopClass() {
    for (Class& c : classes_) {
      if (c.size > 0) return &c;
    }
    return nullptr;
  }
  const Class* TopClass() const { return const_cast<BatchQueue*>(this)->TopClass(); }

  static absl::Time Oldest(const Group& group) {
    absl::Time oldest = absl::InfiniteFuture();
    for (const Entry& e : group.entries) oldest = std::min(oldest, e.enqueued);
    return oldest;
  }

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
           now >= Oldest(group) + Delay();
  }

  static Group* FindGroup(Class& c, const std::string& key) {
    for (Group& group : c.groups) {
      if (group.key == key) return &group;
    }
    return nullptr;
  }

  std::vector<Task> TakeBatch(Class& c, typename std::list<Group>::iterator group) {
    std::vector<Task> batch;
    const size_t count = BatchCount(*group);
    while (batch.size() < count) {
      Entry& entry = group->entries.front();
      c.virtual_time = std::max(c.virtual_time, entry.tag);
      --c.flows.find(entry.flow)->second.queued;
      batch.push_back(std::move(entry.task));
      group->entries.pop_front();
    }
    for (auto it = c.flows.begin(); it != c.flows.end();) {
      const FlowState& state = it->second;
      if (state.queued == 0 && state.finish <= c.virtual_time) {
        c.flows.erase(it++);
      } else {
        ++it;
      }
    }
    c.size -= batch.size();
    size_ -= batch.size();
    if (group->entries.empty()) c.groups.erase(group);
    return batch;
  }

  BatchingOptions options_;
  CostFn cost_;
  int64_t max_batch_cost_;
  Class classes_[kPriorityClasses];  // indexed by Priority, highest first
  uint64_t next_sequence_ = 0;
  size_t size_ = 0;
};

}  // namespace depth::server

#endif  // DEPTH_SERVER_SCHEDULING_BATCH_QUEUE_H_
