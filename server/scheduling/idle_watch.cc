#include "server/scheduling/idle_watch.h"

namespace depth::server {

absl::StatusOr<std::unique_ptr<IdleWatch>> IdleWatch::Create(const Options& options) {
  if (options.idle <= absl::ZeroDuration()) {
    return absl::InvalidArgumentError("IdleWatch: idle must be > 0");
  }
  if (!options.on_idle) return absl::InvalidArgumentError("IdleWatch: on_idle is required");
  return std::unique_ptr<IdleWatch>(new IdleWatch(options));
}

IdleWatch::IdleWatch(const Options& options)
    : options_(options),
      clock_(options.clock ? *options.clock : RealClock::Get()),
      idle_since_(clock_.Now()),
      thread_([this] { Watch(); }) {}

IdleWatch::~IdleWatch() {
  {
    absl::MutexLock lock(&mu_);
    stopping_ = true;
    changed_.SignalAll();
  }
  thread_.join();
}

void IdleWatch::Begin() {
  absl::MutexLock lock(&mu_);
  ++in_flight_;
  worked_since_run_ = true;
}

void IdleWatch::End() {
  absl::MutexLock lock(&mu_);
  if (--in_flight_ == 0) {
    idle_since_ = clock_.Now();
    changed_.SignalAll();
  }
}

uint64_t IdleWatch::runs() const {
  absl::MutexLock lock(&mu_);
  return runs_;
}

void IdleWatch::Watch() {
  absl::MutexLock lock(&mu_);
  while (!stopping_) {
    const bool due = in_flight_ == 0 && worked_since_run_;
    if (!due) {
      // Woken by End (the count at 0) or the destructor.
      changed_.Wait(&mu_);
      continue;
    }
    const absl::Time at = idle_since_ + options_.idle;
    if (clock_.Now() < at) {
      clock_.WaitUntil(changed_, mu_, at);
      continue;
    }
    worked_since_run_ = false;
    mu_.Unlock();
    options_.on_idle();
    mu_.Lock();
    ++runs_;
  }
}

}  // namespace depth::server
