// Runs an action once the server has had no work in flight for a while: the
// idle server returns its freed memory to the system (malloc_trim), while a
// busy one keeps it for speed. Work is counted by Begin/End pairs (each call
// and stream frame in flight, service/inflight_limiter.h); after the count has
// stayed 0 for `idle`, `on_idle` runs once on the watch's own thread, and again
// only after new work has come and gone. Thread-safe; Begin/End never block on
// `on_idle`.
#ifndef DEPTH_SERVER_SCHEDULING_IDLE_WATCH_H_
#define DEPTH_SERVER_SCHEDULING_IDLE_WATCH_H_

#include <cstdint>
#include <functional>
#include <memory>
#include <thread>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "server/base/clock.h"

namespace depth::server {

class IdleWatch {
 public:
  struct Options {
    // How long no work must be in flight before `on_idle` runs; > 0.
    absl::Duration idle = absl::Seconds(30);
    // Required.
    std::function<void()> on_idle;
    // null = RealClock::Get(); must outlive the watch.
    const Clock* clock = nullptr;
  };

  // INVALID_ARGUMENT for an idle time <= 0 or no action.
  static absl::StatusOr<std::unique_ptr<IdleWatch>> Create(const Options& options);
  // Waits for an `on_idle` that is running.
  ~IdleWatch();

  void Begin();
  // Once per Begin.
  void End();
  // Times on_idle has run (tests, logs).
  uint64_t runs() const;

 private:
  explicit IdleWatch(const Options& options);
  void Watch();

  const Options options_;
  const Clock& clock_;
  mutable absl::Mutex mu_;
  absl::CondVar changed_;
  int64_t in_flight_ ABSL_GUARDED_BY(mu_) = 0;
  // When the count last fell to 0; work since the last run.
  absl::Time idle_since_ ABSL_GUARDED_BY(mu_);
  bool worked_since_run_ ABSL_GUARDED_BY(mu_) = false;
  uint64_t runs_ ABSL_GUARDED_BY(mu_) = 0;
  bool stopping_ ABSL_GUARDED_BY(mu_) = false;
  std::thread thread_;
};

}  // namespace depth::server

#endif  // DEPTH_SERVER_SCHEDULING_IDLE_WATCH_H_
