#include "server/service/open_call_limit.h"

#include <utility>

#include "absl/strings/str_cat.h"

namespace depth::server {

OpenCallLimit::Slot& OpenCallLimit::Slot::operator=(Slot&& other) noexcept {
  if (this != &other) {
    Release();
    limit_ = std::exchange(other.limit_, nullptr);
  }
  return *this;
}

void OpenCallLimit::Slot::Release() {
  if (limit_ != nullptr) std::exchange(limit_, nullptr)->open_.fetch_sub(1);
}

absl::StatusOr<OpenCallLimit::Slot> OpenCallLimit::Open() {
  const uint32_t before = open_.fetch_add(1);
  if (max_open_ > 0 && before >= max_open_) {
    open_.fetch_sub(1);
    return absl::ResourceExhaustedError(absl::StrCat(
        "the server has ", max_open_, " calls and streams open, the most --max_open_calls=",
        max_open_, " allows; retry later or on another replica"));
  }
  return Slot(this);
}

}  // namespace depth::server
