#include "server/service/callers.h"

#include <optional>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "depth/v1/depth_service.pb.h"

namespace depth::server {
namespace {

std::optional<Priority> FromProto(int requested) {
  switch (requested) {
    case depth::v1::PRIORITY_UNSPECIFIED:
    case depth::v1::PRIORITY_NORMAL:
      return Priority::kNormal;
    case depth::v1::PRIORITY_HIGH:
      return Priority::kHigh;
    case depth::v1::PRIORITY_BACKGROUND:
      return Priority::kBackground;
  }
  return std::nullopt;
}

std::string ProtoName(Priority priority) {
  switch (priority) {
    case Priority::kHigh:
      return depth::v1::Priority_Name(depth::v1::PRIORITY_HIGH);
    case Priority::kNormal:
      return depth::v1::Priority_Name(depth::v1::PRIORITY_NORMAL);
    case Priority::kBackground:
      return depth::v1::Priority_Name(depth::v1::PRIORITY_BACKGROUND);
  }
  return "";
}

}  // namespace

std::string PeerWithoutPort(absl::string_view peer) {
  if (!absl::StartsWith(peer, "ipv4:") && !absl::StartsWith(peer, "ipv6:")) {
    return std::string(peer);
  }
  const size_t colon = peer.rfind(':');
  // "ipv6:[::1]:5000": the port follows the bracket.
  if (colon == absl::string_view::npos || colon < 5 ||
      (absl::StartsWith(peer, "ipv6:[") && peer[colon - 1] != ']')) {
    return std::string(peer);
  }
  return std::string(peer.substr(0, colon));
}

absl::StatusOr<Caller> IdentifyCaller(const Tenant* tenant, absl::string_view client_id,
                                      absl::string_view peer) {
  Caller caller;
  if (tenant != nullptr) {
    caller.id = absl::StrCat("tenant:", tenant->name);
    caller.weight = tenant->weight;
    caller.max_priority = tenant->max_priority;
    caller.tenant = tenant->name;
    caller.metrics_tenant = tenant->named ? tenant->name : "other";
    return caller;
  }
  if (client_id.size() > kMaxClientIdLength) {
    return absl::InvalidArgumentError(absl::StrCat(kClientIdMetadata, " has ", client_id.size(),
                                                   " characters, more than ",
                                                   kMaxClientIdLength));
  }
  caller.id = client_id.empty() ? absl::StrCat("peer:", PeerWithoutPort(peer))
                                : absl::StrCat("client:", client_id);
  return caller;
}

absl::StatusOr<Priority> AdmitPriority(const Caller& caller, int requested,
                                       absl::string_view field) {
  const std::optional<Priority> priority = FromProto(requested);
  if (!priority) {
    return absl::InvalidArgumentError(absl::StrCat(
        field, ": unknown priority ", requested, " (PRIORITY_NORMAL, PRIORITY_HIGH or PRIORITY_BACKGROUND)"));
  }
  // Lower enum values are higher classes.
  if (int(*priority) < int(caller.max_priority)) {
    return absl::PermissionDeniedError(absl::StrCat(
        "tenant '", caller.tenant, "' may ask for ", ProtoName(caller.max_priority),
        " at most; ", field, " is ", ProtoName(*priority)));
  }
  return *priority;
}

absl::string_view PriorityLabel(int requested) {
  const std::optional<Priority> priority = FromProto(requested);
  return priority ? PriorityName(*priority) : "unknown";
}

}  // namespace depth::server
