// Counts each caller's calls and stream frames in flight against
// --max_inflight_per_client, so that one caller's flood is refused at the
// door instead of filling the queues, and tells an IdleWatch of all of them
// (the server's work in flight). Thread-safe.
#ifndef DEPTH_SERVER_SERVICE_INFLIGHT_LIMITER_H_
#define DEPTH_SERVER_SERVICE_INFLIGHT_LIMITER_H_

#include <cstdint>
#include <string>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_map.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "server/scheduling/idle_watch.h"

namespace depth::server {

class InflightLimiter {
 public:
  // One call or frame in flight until Release or destruction.
  class Slot {
   public:
    Slot() = default;
    Slot(Slot&& other) noexcept { *this = std::move(other); }
    Slot& operator=(Slot&& other) noexcept;
    ~Slot() { Release(); }
    void Release();

   private:
    friend class InflightLimiter;
    Slot(InflightLimiter* limiter, std::string caller)
        : limiter_(limiter), caller_(std::move(caller)) {}
    InflightLimiter* limiter_ = nullptr;
    std::string caller_;
  };

  // max_per_caller 0: no limit (Acquire always succeeds and counts no
  // caller). `activity` (null: none) is told of every slot; it must outlive
  // the slots.
  explicit InflightLimiter(uint32_t max_per_caller, IdleWatch* activity = nullptr)
      : max_per_caller_(max_per_caller), activity_(activity) {}

  // RESOURCE_EXHAUSTED naming `caller` and the limit when it already has
  // max_per_caller in flight. The limiter must outlive the slot.
  absl::StatusOr<Slot> Acquire(const std::string& caller);

  uint32_t InFlight(const std::string& caller) const;

 private:
  void Release(const std::string& caller);

  const uint32_t max_per_caller_;
  IdleWatch* const activity_;
  mutable absl::Mutex mu_;
  // Callers with something in flight only.
  absl::flat_hash_map<std::string, uint32_t> in_flight_ ABSL_GUARDED_BY(mu_);
};

}  // namespace depth::server

#endif  // DEPTH_SERVER_SERVICE_INFLIGHT_LIMITER_H_
