#include "server/scheduling/batch_queue.h"

namespace depth::server {

absl::Status ValidateBatchingOptions(const BatchingOptions& options) {
  if (options.max_batch_size < 1) {
    return absl::InvalidArgumentError("max_batch_size must be at least 1");
  }
  if (options.max_queue_delay_us < 0) {
    return absl::InvalidArgumentError("max_queue_delay_us must not be negative");
  }
  if (options.max_queue < 1) return absl::InvalidArgumentError("max_queue must be at least 1");
  return absl::OkStatus();
}

}  // namespace depth::server
