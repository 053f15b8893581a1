// The server-wide cap on calls and streams open at once (--max_open_calls):
// DepthService's unary calls and StreamStereo streams and health Watch
// streams each hold a slot while open, so that idle streams spread over many
// connections cannot grow the server's memory without bound. Beyond the cap a
// call is refused with RESOURCE_EXHAUSTED naming the limit. Thread-safe;
// never blocks.
#ifndef DEPTH_SERVER_SERVICE_OPEN_CALL_LIMIT_H_
#define DEPTH_SERVER_SERVICE_OPEN_CALL_LIMIT_H_

#include <atomic>
#include <cstdint>

#include "absl/status/statusor.h"

namespace depth::server {

class OpenCallLimit {
 public:
  // One open call until Release or destruction.
  class Slot {
   public:
    Slot() = default;
    Slot(Slot&& other) noexcept { *this = std::move(other); }
    Slot& operator=(Slot&& other) noexcept;
    ~Slot() { Release(); }
    void Release();

   private:
    friend class OpenCallLimit;
    explicit Slot(OpenCallLimit* limit) : limit_(limit) {}
    OpenCallLimit* limit_ = nullptr;
  };

  // 0: no limit (Open always succeeds; open() still counts).
  explicit OpenCallLimit(uint32_t max_open) : max_open_(max_open) {}

  // RESOURCE_EXHAUSTED when max_open calls are open. The limit must outlive
  // the slot.
  absl::StatusOr<Slot> Open();
  uint32_t open() const { return open_.load(std::memory_order_relaxed); }
  uint32_t max_open() const { return max_open_; }

 private:
  const uint32_t max_open_;
  std::atomic<uint32_t> open_{0};
};

}  // namespace depth::server

#endif  // DEPTH_SERVER_SERVICE_OPEN_CALL_LIMIT_H_
