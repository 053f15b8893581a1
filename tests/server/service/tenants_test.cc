#include "server/service/tenants.h"

#include <gtest/gtest.h>

namespace depth::server {
namespace {

TEST(TenantTableTest, ATokenAloneKeepsTheOldMeaning) {
  absl::StatusOr<TenantTable> table = TenantTable::Parse("# fleet\n  secret-token  \n\n", "t.txt");
  ASSERT_TRUE(table.ok()) << table.status();
  const Tenant* tenant = table->FindByToken("secret-token");
  ASSERT_NE(tenant, nullptr);
  // A stable name that does not contain the secret.
  EXPECT_EQ(tenant->name.rfind("token-", 0), 0u) << tenant->name;
  EXPECT_EQ(tenant->name.size(), 6u + 8u);
  EXPECT_EQ(tenant->name.find("secret"), std::string::npos);
  EXPECT_EQ(tenant->weight, 1);
  EXPECT_EQ(tenant->max_priority, Priority::kNormal);
  EXPECT_FALSE(tenant->named);
  EXPECT_EQ(TenantTable::Parse("secret-token\n", "t.txt")->FindByToken("secret-token")->name,
            tenant->name);
}

TEST(TenantTableTest, OnlyTheWholeTokenMatchesAmongSeveral) {
  absl::StatusOr<TenantTable> table =
      TenantTable::Parse("alpha-token a\nbeta-token b # second\ngamma-token c\n", "t.txt");
  ASSERT_TRUE(table.ok()) << table.status();
  EXPECT_EQ(table->token_count(), 3u);
  EXPECT_EQ(table->FindByToken("alpha-token")->name, "a");
  EXPECT_EQ(table->FindByToken("beta-token")->name, "b");
  EXPECT_EQ(table->FindByToken("gamma-token")->name, "c");
  for (const char* near : {"beta-toke", "beta-token ", "Beta-token", "", "beta-token # second"}) {
    EXPECT_EQ(table->FindByToken(near), nullptr) << near;
  }
}

TEST(TenantTableTest, TenantWeightAndHighestClass) {
  absl::StatusOr<TenantTable> table = TenantTable::Parse(
      "tok-a robots 2.5 HIGH   # the fleet\n"
      "tok-b robots 2.5 priority_high\n"
      "tok-c batch 1 background\n"
      "tok-d mapping\n",
      "t.txt");
  ASSERT_TRUE(table.ok()) << table.status();
  EXPECT_EQ(table->token_count(), 4u);
  const Tenant* robots = table->FindByToken("tok-b");
  ASSERT_NE(robots, nullptr);
  EXPECT_EQ(robots->name, "robots");
  EXPECT_EQ(robots->weight, 2.5);
  EXPECT_EQ(robots->max_priority, Priority::kHigh);
  EXPECT_TRUE(robots->named);
  EXPECT_EQ(table->FindByToken("tok-c")->max_priority, Priority::kBackground);
  EXPECT_EQ(table->FindByToken("tok-d")->max_priority, Priority::kNormal);
  EXPECT_EQ(table->FindByName("mapping"), table->FindByToken("tok-d"));
  EXPECT_EQ(table->FindByToken("tok-a # the fleet"), nullptr);
  EXPECT_EQ(table->FindByToken("unknown"), nullptr);
}

TEST(TenantTableTest, MalformedLinesAreRefusedNamingTheLine) {
  const struct {
    const char* text;
    const char* says;
  } cases[] = {
      {"ok\ntok robots zero\n", "line 2: weight 'zero'"},
      {"tok robots -1\n", "line 1: weight '-1'"},
      {"tok robots inf\n", "weight 'inf'"},
      {"tok robots 1 urgent\n", "unknown priority 'urgent'"},
      {"tok robots 1 high extra\n", "too many fields"},
      {"tok a\ntok b\n", "line 2: a token listed twice"},
      {"t1 robots 2\nt2 robots 3\n", "tenant 'robots' is given another weight"},
      {"# nothing\n\n", "no token"},
  };
  for (const auto& c : cases) {
    absl::StatusOr<TenantTable> table = TenantTable::Parse(c.text, "tokens.txt");
    ASSERT_FALSE(table.ok()) << c.text;
    EXPECT_EQ(table.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_NE(table.status().message().find(c.says), std::string::npos) << table.status();
    EXPECT_NE(table.status().message().find("tokens.txt"), std::string::npos) << table.status();
  }
}

}  // namespace
}  // namespace depth::server
