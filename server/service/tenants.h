// The tenants of a token file (--auth_token_file): which bearer token belongs
// to whom, with the tenant's fair-share weight and the highest scheduling
// class it may ask for. gRPC-free.
//
// One line per token: `TOKEN [TENANT [WEIGHT [MAX_PRIORITY]]]`, fields
// separated by blanks, `#` starting a comment anywhere on a line. A line with the token
// alone keeps the old format's meaning: tenant "token-" + the first 8 hex
// digits of the token's SHA-256 (so no secret reaches logs), weight 1, highest
// class NORMAL. WEIGHT is a positive number (default 1); MAX_PRIORITY is
// high, normal or background (case-insensitive, PRIORITY_ prefix allowed;
// default normal). Several tokens may share a tenant when their weights and
// classes agree. Only tenants named in the file get per-tenant metrics.
#ifndef DEPTH_SERVER_SERVICE_TENANTS_H_
#define DEPTH_SERVER_SERVICE_TENANTS_H_

#include <array>
#include <string>
#include <vector>

#include "absl/container/flat_hash_map.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "server/scheduling/flow.h"

namespace depth::server {

struct Tenant {
  std::string name;
  // Share of its unary calls (and each of its streams) relative to others.
  double weight = 1;
  // The highest class its requests may ask for.
  Priority max_priority = Priority::kNormal;
  // Named in the file (not derived from the token): counted in metrics.
  bool named = false;
};

class TenantTable {
 public:
  // INVALID_ARGUMENT naming `source` and the line for a malformed line or
  // two lines that disagree on a tenant; a file with no token is one too.
  static absl::StatusOr<TenantTable> Parse(absl::string_view text, absl::string_view source);

  // Null for an unknown token / name. A token is found in time independent
  // of its content: its SHA-256 is compared (CRYPTO_memcmp) with every
  // listed token's, so no early exit tells an attacker how much matched.
  const Tenant* FindByToken(absl::string_view token) const;
  const Tenant* FindByName(absl::string_view name) const;
  size_t token_count() const { return tokens_.size(); }

 private:
  using Digest = std::array<unsigned char, 32>;
  struct Token {
    Digest digest;
    std::string tenant;
  };
  std::vector<Token> tokens_;
  absl::flat_hash_map<std::string, Tenant> tenants_;
};

// "high", "normal", "background" (any case, optional "priority_" prefix).
absl::StatusOr<Priority> ParsePriorityName(absl::string_view name);

}  // namespace depth::server

#endif  // DEPTH_SERVER_SERVICE_TENANTS_H_
