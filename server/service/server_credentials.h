// Transport security of the server: plaintext, TLS, or mutual TLS, and
// optional bearer tokens checked by an AuthMetadataProcessor before any
// DepthService handler runs (missing or wrong token -> UNAUTHENTICATED; the
// health service stays open for probes; the scheme "Bearer" in any case).
// The processor puts the token's tenant (tenants.h) into the call's auth
// context, where TenantOf finds it. Tokens need TLS: they must not travel in
// clear text.
#ifndef DEPTH_SERVER_SERVICE_SERVER_CREDENTIALS_H_
#define DEPTH_SERVER_SERVICE_SERVER_CREDENTIALS_H_

#include <memory>
#include <string>

#include <grpcpp/security/server_credentials.h>

#include "absl/status/statusor.h"
#include "server/service/tenants.h"

namespace depth::server {

struct SecurityOptions {
  // PEM server certificate chain and private key; both or neither.
  std::string tls_cert;
  std::string tls_key;
  // PEM CA bundle; when set, clients must present a certificate it signed.
  std::string tls_client_ca;
  // File with accepted bearer tokens and their tenants (tenants.h).
  std::string auth_token_file;
};

struct ServerSecurity {
  std::shared_ptr<grpc::ServerCredentials> credentials;
  // The token file's tenants; null without tokens.
  std::shared_ptr<const TenantTable> tenants;
};

// INVALID_ARGUMENT for inconsistent options or a malformed token file,
// NOT_FOUND for unreadable files.
absl::StatusOr<ServerSecurity> MakeServerSecurity(const SecurityOptions& options);

// The auth-context property holding an authenticated call's tenant name.
inline constexpr char kTenantProperty[] = "depth.tenant";

}  // namespace depth::server

#endif  // DEPTH_SERVER_SERVICE_SERVER_CREDENTIALS_H_
