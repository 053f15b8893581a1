// Who a queued task belongs to, for fair scheduling between callers: its
// flow (a stream, or one caller's unary calls), the flow's class and its
// weight. See batch_queue.h for how they are served.
#ifndef DEPTH_SERVER_SCHEDULING_FLOW_H_
#define DEPTH_SERVER_SCHEDULING_FLOW_H_

#include <string>

#include "absl/strings/string_view.h"

namespace depth::server {

// Scheduling classes, highest first; strict between classes.
enum class Priority { kHigh = 0, kNormal = 1, kBackground = 2 };
inline constexpr int kPriorityClasses = 3;

// "high", "normal", "background": metric labels and messages.
absl::string_view PriorityName(Priority priority);

struct Flow {
  // Tasks with equal ids share one fair share of their class.
  std::string id;
  Priority priority = Priority::kNormal;
  // Share relative to the other flows of the class; > 0.
  double weight = 1;
};

}  // namespace depth::server

#endif  // DEPTH_SERVER_SCHEDULING_FLOW_H_
