// Transport security of the server: plaintext, TLS, or mutual TLS, and
// optional bearer tokens checked by an AuthMetadataProcessor before any
// DepthService handler runs (missing or wrong token -> UNAUTHENTICATED; the
// health service stays open for probes). Tokens need TLS: they must not
// travel in clear text.
#ifndef DEPTH_SERVER_SERVICE_SERVER_CREDENTIALS_H_
#define DEPTH_SERVER_SERVICE_SERVER_CREDENTIALS_H_

#include <memory>
#include <string>

#include <grpcpp/security/server_credentials.h>

#include "absl/status/statusor.h"

namespace depth::server {

struct SecurityOptions {
  // PEM server certificate chain and private key; both or neither.
  std::string tls_cert;
  std::string tls_key;
  // PEM CA bundle; when set, clients must present a certificate it signed.
  std::string tls_client_ca;
  // File with accepted bearer tokens, one per line ('#' starts a comment).
  std::string auth_token_file;
};

// INVALID_ARGUMENT for inconsistent options, NOT_FOUND for unreadable files.
absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> MakeServerCredentials(
    const SecurityOptions& options);

}  // namespace depth::server

#endif  // DEPTH_SERVER_SERVICE_SERVER_CREDENTIALS_H_
