// The process's memory budget for computing batches: a batch reserves its
// estimated peak (the engines' EstimatePeakBytes) while it computes and releases it after, so
// the batches in flight together never exceed the budget.
//
// Reserve blocks until the bytes fit beside the reservations held, in the
// order the calls arrived (a ticket each): a large reservation waiting for
// room is never overtaken by smaller ones that came after it, so it cannot
// starve. Callers must never hold a reservation while they wait for another
// (the pools reserve one batch at a time and release before calling back),
// so a wait always ends when the running batches finish. A reservation larger
// than the capacity is a caller bug (admission refuses such requests) and is
// granted alone, once nothing else is held. Thread-safe.
#ifndef DEPTH_SERVER_SCHEDULING_MEMORY_BUDGET_H_
#define DEPTH_SERVER_SCHEDULING_MEMORY_BUDGET_H_

#include <cstdint>

#include "absl/base/thread_annotations.h"
#include "absl/synchronization/mutex.h"

namespace depth::server {

class MemoryBudget;

// Bytes held in a budget until destroyed or Released. Movable.
class MemoryReservation {
 public:
  MemoryReservation() = default;
  MemoryReservation(MemoryReservation&& other) noexcept;
  MemoryReservation& operator=(MemoryReservation&& other) noexcept;
  ~MemoryReservation() { Release(); }

  int64_t bytes() const { return bytes_; }
  // Gives back part of the bytes (items dropped before compute); never grows.
  void ShrinkTo(int64_t bytes);
  void Release();

 private:
  friend class MemoryBudget;
  MemoryReservation(MemoryBudget* budget, int64_t bytes) : budget_(budget), bytes_(bytes) {}
  MemoryBudget* budget_ = nullptr;
  int64_t bytes_ = 0;
};

class MemoryBudget {
 public:
  // capacity_bytes <= 0: no limit (every reservation is granted at once).
  explicit MemoryBudget(int64_t capacity_bytes) : capacity_(capacity_bytes) {}
  MemoryBudget(const MemoryBudget&) = delete;
  MemoryBudget& operator=(const MemoryBudget&) = delete;

  int64_t capacity() const;
  bool limited() const { return capacity() > 0; }
  // Whether `bytes` can ever be reserved.
  bool Fits(int64_t bytes) const;
  // Lowers a limited capacity to `bytes` (> 0) when that is less: the
  // server's budget once a CUDA device tells what its models left free.
  // Reservations held stay; new ones wait until they fit the new capacity.
  void LimitTo(int64_t bytes);

  // Blocks until granted (see the header comment).
  MemoryReservation Reserve(int64_t bytes);

  int64_t in_use() const;
  // The most bytes held at once since construction.
  int64_t peak_in_use() const;
  // Calls blocked in Reserve right now.
  int waiting() const;

 private:
  friend class MemoryReservation;
  void Give(int64_t bytes);

  mutable absl::Mutex mu_;
  int64_t capacity_ ABSL_GUARDED_BY(mu_);
  int64_t in_use_ ABSL_GUARDED_BY(mu_) = 0;
  int64_t peak_ ABSL_GUARDED_BY(mu_) = 0;
  uint64_t next_ticket_ ABSL_GUARDED_BY(mu_) = 0;
  uint64_t serving_ ABSL_GUARDED_BY(mu_) = 0;
};

}  // namespace depth::server

#endif  // DEPTH_SERVER_SCHEDULING_MEMORY_BUDGET_H_
