#include "server/service/callers.h"

#include <gtest/gtest.h>

#include <string>

#include "depth/v1/depth_service.pb.h"

namespace depth::server {
namespace {

TEST(CallersTest, PeersLoseTheirPortOnly) {
  EXPECT_EQ(PeerWithoutPort("ipv4:10.0.0.7:51234"), "ipv4:10.0.0.7");
  EXPECT_EQ(PeerWithoutPort("ipv6:[::1]:5000"), "ipv6:[::1]");
  EXPECT_EQ(PeerWithoutPort("ipv6:[fe80::1%eth0]:443"), "ipv6:[fe80::1%eth0]");
  EXPECT_EQ(PeerWithoutPort("unix:/run/depth.sock"), "unix:/run/depth.sock");
  EXPECT_EQ(PeerWithoutPort("ipv4:10.0.0.7"), "ipv4:10.0.0.7");
}

TEST(CallersTest, TheTenantThenTheClientIdThenThePeerNameTheCaller) {
  Tenant robots{"robots", 3, Priority::kHigh, true};
  absl::StatusOr<Caller> by_token = IdentifyCaller(&robots, "ignored", "ipv4:1.2.3.4:5");
  ASSERT_TRUE(by_token.ok());
  EXPECT_EQ(by_token->id, "tenant:robots");
  EXPECT_EQ(by_token->weight, 3);
  EXPECT_EQ(by_token->max_priority, Priority::kHigh);
  EXPECT_EQ(by_token->metrics_tenant, "robots");

  Tenant unnamed{"token-0123abcd", 1, Priority::kNormal, false};
  EXPECT_EQ(IdentifyCaller(&unnamed, "", "")->metrics_tenant, "other");

  absl::StatusOr<Caller> by_id = IdentifyCaller(nullptr, "robot-7", "ipv4:1.2.3.4:5");
  EXPECT_EQ(by_id->id, "client:robot-7");
  EXPECT_EQ(by_id->max_priority, Priority::kHigh);  // no tokens: every class
  EXPECT_EQ(by_id->metrics_tenant, "");
  EXPECT_EQ(IdentifyCaller(nullptr, "", "ipv4:1.2.3.4:5")->id, "peer:ipv4:1.2.3.4");

  absl::StatusOr<Caller> too_long =
      IdentifyCaller(nullptr, std::string(kMaxClientIdLength + 1, 'x'), "ipv4:1.2.3.4:5");
  EXPECT_EQ(too_long.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(too_long.status().message().find(kClientIdMetadata), std::string::npos);
}

TEST(CallersTest, PrioritiesAreCheckedAgainstTheCallersHighestClass) {
  Caller anyone = *IdentifyCaller(nullptr, "robot-7", "");
  EXPECT_EQ(*AdmitPriority(anyone, depth::v1::PRIORITY_UNSPECIFIED, "options.priority"),
            Priority::kNormal);
  EXPECT_EQ(*AdmitPriority(anyone, depth::v1::PRIORITY_HIGH, "options.priority"), Priority::kHigh);
  EXPECT_EQ(*AdmitPriority(anyone, depth::v1::PRIORITY_BACKGROUND, "priority"),
            Priority::kBackground);

  absl::StatusOr<Priority> unknown = AdmitPriority(anyone, 7, "options.priority");
  EXPECT_EQ(unknown.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(unknown.status().message().find("options.priority"), std::string::npos);

  Tenant batch{"batch", 1, Priority::kNormal, true};
  Caller limited = *IdentifyCaller(&batch, "", "");
  EXPECT_EQ(*AdmitPriority(limited, depth::v1::PRIORITY_NORMAL, "priority"), Priority::kNormal);
  absl::StatusOr<Priority> above = AdmitPriority(limited, depth::v1::PRIORITY_HIGH, "priority");
  EXPECT_EQ(above.status().code(), absl::StatusCode::kPermissionDenied);
  EXPECT_NE(above.status().message().find("'batch'"), std::string::npos) << above.status();
  EXPECT_NE(above.status().message().find("PRIORITY_HIGH"), std::string::npos) << above.status();

  EXPECT_EQ(PriorityLabel(depth::v1::PRIORITY_UNSPECIFIED), "normal");
  EXPECT_EQ(PriorityLabel(depth::v1::PRIORITY_BACKGROUND), "background");
  EXPECT_EQ(PriorityLabel(42), "unknown");
}

}  // namespace
}  // namespace depth::server
