#include "server/service/tenants.h"

#include <cmath>
#include <vector>

#include <openssl/crypto.h>
#include <openssl/sha.h>

#include "absl/strings/ascii.h"
#include "absl/strings/escaping.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"

namespace depth::server {
namespace {

std::array<unsigned char, SHA256_DIGEST_LENGTH> Sha256(absl::string_view text) {
  std::array<unsigned char, SHA256_DIGEST_LENGTH> digest;
  SHA256(reinterpret_cast<const unsigned char*>(text.data()), text.size(), digest.data());
  return digest;
}

// The name of a tenant the file does not name: derived from the token so
// that it is stable across restarts, and hashed so that it reveals nothing.
std::string DerivedTenantName(absl::string_view token) {
  const auto digest = Sha256(token);
  return absl::StrCat("token-", absl::BytesToHexString(absl::string_view(
                                    reinterpret_cast<const char*>(digest.data()), 4)));
}

// The largest weight: far beyond any useful ratio, small enough that
// 1 / weight stays a normal double.
constexpr double kMaxWeight = 1e6;

}  // namespace

absl::StatusOr<Priority> ParsePriorityName(absl::string_view name) {
  std::string lower = absl::AsciiStrToLower(name);
  absl::string_view bare = lower;
  absl::ConsumePrefix(&bare, "priority_");
  // The names are the scheduling classes' own (metric labels too).
  for (int c = 0; c < kPriorityClasses; ++c) {
    if (bare == PriorityName(Priority(c))) return Priority(c);
  }
  return absl::InvalidArgumentError(
      absl::StrCat("unknown priority '", name, "' (high, normal or background)"));
}

absl::StatusOr<TenantTable> TenantTable::Parse(absl::string_view text, absl::string_view source) {
  TenantTable table;
  int line_number = 0;
  for (absl::string_view line : absl::StrSplit(text, '\n')) {
    ++line_number;
    line = absl::StripAsciiWhitespace(line.substr(0, line.find('#')));
    if (line.empty()) continue;
    const std::vector<absl::string_view> fields =
        absl::StrSplit(line, absl::ByAnyChar(" \t"), absl::SkipEmpty());
    const auto error = [&](absl::string_view what) {
      return absl::InvalidArgumentError(
          absl::StrCat(source, " line ", line_number, ": ", what,
                       " (expected TOKEN [TENANT [WEIGHT [MAX_PRIORITY]]])"));
    };
    if (fields.size() > 4) return error("too many fields");
    const std::string token(fields[0]);
    Tenant tenant;
    tenant.named = fields.size() > 1;
    tenant.name = tenant.named ? std::string(fields[1]) : DerivedTenantName(token);
    if (fields.size() > 2 &&
        (!absl::SimpleAtod(fields[2], &tenant.weight) || !std::isfinite(tenant.weight) ||
         tenant.weight <= 0 || tenant.weight > kMaxWeight)) {
      return error(absl::StrCat("weight '", fields[2], "' is not a number in (0, ", kMaxWeight, "]"));
    }
    if (fields.size() > 3) {
      absl::StatusOr<Priority> max = ParsePriorityName(fields[3]);
      if (!max.ok()) return error(max.status().message());
      tenant.max_priority = *max;
    }
    const Digest digest = Sha256(token);
    for (const Token& listed : table.tokens_) {
      if (listed.digest == digest) return error("a token listed twice");
    }
    auto [existing, inserted] = table.tenants_.try_emplace(tenant.name, tenant);
    if (!inserted && (existing->second.weight != tenant.weight ||
                      existing->second.max_priority != tenant.max_priority)) {
      return error(absl::StrCat("tenant '", tenant.name,
                                "' is given another weight or highest priority than before"));
    }
    table.tokens_.push_back({digest, tenant.name});
  }
  if (table.tokens_.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(source, ": no token"));
  }
  return table;
}

const Tenant* TenantTable::FindByToken(absl::string_view token) const {
  const Digest digest = Sha256(token);
  const std::string* tenant = nullptr;
  for (const Token& listed : tokens_) {
    // Every digest is compared: the time does not depend on which matched.
    if (CRYPTO_memcmp(listed.digest.data(), digest.data(), digest.size()) == 0) {
      tenant = &listed.tenant;
    }
  }
  return tenant == nullptr ? nullptr : FindByName(*tenant);
}

const Tenant* TenantTable::FindByName(absl::string_view name) const {
  auto it = tenants_.find(name);
  return it == tenants_.end() ? nullptr : &it->second;
}

}  // namespace depth::server
