#include "server/base/clock.h"

#include "absl/time/clock.h"

namespace depth::server {

absl::Time RealClock::Now() const { return absl::Now(); }

void RealClock::WaitUntil(absl::CondVar& cv, absl::Mutex& mu, absl::Time deadline) const {
  cv.WaitWithDeadline(&mu, deadline);
}

const RealClock& RealClock::Get() {
  static const RealClock* const clock = new RealClock;
  return *clock;
}

absl::Time FakeClock::Now() const {
  absl::MutexLock lock(&mu_);
  return now_;
}

void FakeClock::WaitUntil(absl::CondVar& cv, absl::Mutex& mu, absl::Time deadline) const {
  if (Now() >= deadline) return;
  cv.WaitWithTimeout(&mu, absl::Milliseconds(1));
}

void FakeClock::Advance(absl::Duration d) {
  absl::MutexLock lock(&mu_);
  now_ += d;
}

double MillisSince(const Clock& clock, absl::Time start) {
  return absl::ToDoubleMilliseconds(clock.Now() - start);
}

}  // namespace depth::server
