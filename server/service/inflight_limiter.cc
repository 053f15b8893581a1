#include "server/service/inflight_limiter.h"

#include <utility>

#include "absl/strings/str_cat.h"

namespace depth::server {

InflightLimiter::Slot& InflightLimiter::Slot::operator=(Slot&& other) noexcept {
  if (this != &other) {
    Release();
    limiter_ = std::exchange(other.limiter_, nullptr);
    caller_ = std::move(other.caller_);
  }
  return *this;
}

void InflightLimiter::Slot::Release() {
  if (limiter_ != nullptr) std::exchange(limiter_, nullptr)->Release(caller_);
}

absl::StatusOr<InflightLimiter::Slot> InflightLimiter::Acquire(const std::string& caller) {
  if (max_per_caller_ == 0 && activity_ == nullptr) return Slot();
  if (max_per_caller_ > 0) {
    absl::MutexLock lock(&mu_);
    uint32_t& count = in_flight_[caller];
    if (count >= max_per_caller_) {
      return absl::ResourceExhaustedError(absl::StrCat(
          caller, " already has ", count, " calls and stream frames in flight, the most "
          "--max_inflight_per_client=", max_per_caller_, " allows; retry when one is answered"));
    }
    ++count;
  }
  if (activity_ != nullptr) activity_->Begin();
  return Slot(this, caller);
}

uint32_t InflightLimiter::InFlight(const std::string& caller) const {
  absl::MutexLock lock(&mu_);
  auto it = in_flight_.find(caller);
  return it == in_flight_.end() ? 0 : it->second;
}

void InflightLimiter::Release(const std::string& caller) {
  if (max_per_caller_ > 0) {
    absl::MutexLock lock(&mu_);
    auto it = in_flight_.find(caller);
    if (--it->second == 0) in_flight_.erase(it);
  }
  if (activity_ != nullptr) activity_->End();
}

}  // namespace depth::server
