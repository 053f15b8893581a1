#include "server/scheduling/flow.h"

namespace depth::server {

absl::string_view PriorityName(Priority priority) {
  switch (priority) {
    case Priority::kHigh:
      return "high";
    case Priority::kNormal:
      return "normal";
    case Priority::kBackground:
      return "background";
  }
  return "normal";
}

}  // namespace depth::server
