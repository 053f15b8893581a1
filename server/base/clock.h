// The server's time source: call starts, deadlines, latency budgets, queue
// delays and iteration budgets read it, and waits for a time go through it,
// so that tests can run the service, batching, deadline and admission logic
// on a fake clock instead of sleeping. One clock serves a whole server.
// Implementations are thread-safe; RealClock::Get() lives forever.
#ifndef DEPTH_SERVER_BASE_CLOCK_H_
#define DEPTH_SERVER_BASE_CLOCK_H_

#include "absl/base/thread_annotations.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"

namespace depth::server {

class Clock {
 public:
  virtual ~Clock() = default;
  virtual absl::Time Now() const = 0;
  // Waits on `cv` (releasing `mu`, held by the caller) until signalled or
  // until this clock reaches `deadline`; may return early (callers re-check).
  virtual void WaitUntil(absl::CondVar& cv, absl::Mutex& mu, absl::Time deadline) const
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu) = 0;
};

class RealClock final : public Clock {
 public:
  absl::Time Now() const override;
  void WaitUntil(absl::CondVar& cv, absl::Mutex& mu, absl::Time deadline) const override
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu);
  static const RealClock& Get();
};

// Time moves only when a test says so. Waiters re-check every millisecond of
// real time, so an Advance is seen without any wake-up plumbing.
class FakeClock final : public Clock {
 public:
  explicit FakeClock(absl::Time start = absl::FromUnixSeconds(1000)) : now_(start) {}
  absl::Time Now() const override;
  void WaitUntil(absl::CondVar& cv, absl::Mutex& mu, absl::Time deadline) const override
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu);
  void Advance(absl::Duration d);

 private:
  mutable absl::Mutex mu_;
  absl::Time now_ ABSL_GUARDED_BY(mu_);
};

// Milliseconds from `start` to `clock`'s now.
double MillisSince(const Clock& clock, absl::Time start);

}  // namespace depth::server

#endif  // DEPTH_SERVER_BASE_CLOCK_H_
