// Who a call comes from, for fair shares, classes and per-caller limits
// (README "Flows, classes and limits"). gRPC-free: the service passes what
// the transport says (the token's tenant, the depth-client-id metadata, the
// peer's address).
#ifndef DEPTH_SERVER_SERVICE_CALLERS_H_
#define DEPTH_SERVER_SERVICE_CALLERS_H_

#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "server/scheduling/flow.h"
#include "server/service/tenants.h"

namespace depth::server {

// The request metadata key naming a client when no token does.
inline constexpr char kClientIdMetadata[] = "depth-client-id";
// Longest depth-client-id accepted.
inline constexpr size_t kMaxClientIdLength = 128;

struct Caller {
  // One flow for the caller's unary calls, and the key of its calls in
  // flight: "tenant:NAME", "client:ID" or "peer:ADDRESS".
  std::string id;
  double weight = 1;
  // The highest class it may ask for: every class without tokens.
  Priority max_priority = Priority::kHigh;
  // Its tenant's name; empty without tokens.
  std::string tenant;
  // The tenant label of per-tenant metrics: a name the token file gives, or
  // "other"; empty without tokens (no per-tenant metrics).
  std::string metrics_tenant;
};

// The caller of a call: its token's `tenant` when tokens are configured (non
// null), else `client_id` when not empty, else `peer` without its port.
// INVALID_ARGUMENT naming depth-client-id when it is longer than
// kMaxClientIdLength.
absl::StatusOr<Caller> IdentifyCaller(const Tenant* tenant, absl::string_view client_id,
                                      absl::string_view peer);

// A gRPC peer ("ipv4:10.0.0.7:51234", "ipv6:[::1]:5000", "unix:/run/s")
// without its port: one robot's connections share a caller.
std::string PeerWithoutPort(absl::string_view peer);

// The class that `requested` (a depth.v1.Priority value from `field`) asks
// for: INVALID_ARGUMENT naming the field for a value the API does not know,
// PERMISSION_DENIED naming tenant and class when it is above the caller's
// highest.
absl::StatusOr<Priority> AdmitPriority(const Caller& caller, int requested,
                                       absl::string_view field);

// The metric label of a requested priority, valid or not: "high", "normal",
// "background" or "unknown".
absl::string_view PriorityLabel(int requested);

}  // namespace depth::server

#endif  // DEPTH_SERVER_SERVICE_CALLERS_H_
