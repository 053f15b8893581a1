#include "server/scheduling/memory_budget.h"

#include <algorithm>
#include <utility>

namespace depth::server {

MemoryReservation::MemoryReservation(MemoryReservation&& other) noexcept
    : budget_(std::exchange(other.budget_, nullptr)), bytes_(std::exchange(other.bytes_, 0)) {}

MemoryReservation& MemoryReservation::operator=(MemoryReservation&& other) noexcept {
  if (this != &other) {
    Release();
    budget_ = std::exchange(other.budget_, nullptr);
    bytes_ = std::exchange(other.bytes_, 0);
  }
  return *this;
}

void MemoryReservation::ShrinkTo(int64_t bytes) {
  if (budget_ == nullptr || bytes >= bytes_) return;
  budget_->Give(bytes_ - std::max<int64_t>(bytes, 0));
  bytes_ = std::max<int64_t>(bytes, 0);
}

void MemoryReservation::Release() {
  if (budget_ != nullptr) budget_->Give(bytes_);
  budget_ = nullptr;
  bytes_ = 0;
}

MemoryReservation MemoryBudget::Reserve(int64_t bytes) {
  bytes = std::max<int64_t>(bytes, 0);
  absl::MutexLock lock(&mu_);
  const uint64_t ticket = next_ticket_++;
  const auto my_turn_and_room = [&]() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    if (serving_ != ticket) return false;
    return capacity_ <= 0 || in_use_ == 0 || in_use_ + bytes <= capacity_;
  };
  mu_.Await(absl::Condition(&my_turn_and_room));
  ++serving_;
  in_use_ += bytes;
  peak_ = std::max(peak_, in_use_);
  return MemoryReservation(this, bytes);
}

int64_t MemoryBudget::capacity() const {
  absl::MutexLock lock(&mu_);
  return capacity_;
}

bool MemoryBudget::Fits(int64_t bytes) const {
  absl::MutexLock lock(&mu_);
  return capacity_ <= 0 || bytes <= capacity_;
}

void MemoryBudget::LimitTo(int64_t bytes) {
  absl::MutexLock lock(&mu_);
  if (capacity_ > 0 && bytes > 0) capacity_ = std::min(capacity_, bytes);
}

void MemoryBudget::Give(int64_t bytes) {
  absl::MutexLock lock(&mu_);
  in_use_ -= bytes;
}

int64_t MemoryBudget::in_use() const {
  absl::MutexLock lock(&mu_);
  return in_use_;
}

int64_t MemoryBudget::peak_in_use() const {
  absl::MutexLock lock(&mu_);
  return peak_;
}

int MemoryBudget::waiting() const {
  absl::MutexLock lock(&mu_);
  return int(next_ticket_ - serving_);
}

}  // namespace depth::server
