#include "server/service/server_credentials.h"

#include <fstream>
#include <sstream>
#include <utility>
#include <vector>

#include <grpcpp/security/auth_metadata_processor.h>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"

namespace depth::server {
namespace {

absl::StatusOr<std::string> ReadFile(const std::string& path, const char* flag) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat(flag, ": cannot read ", path));
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

class BearerTokenProcessor final : public grpc::AuthMetadataProcessor {
 public:
  explicit BearerTokenProcessor(std::shared_ptr<const TenantTable> tenants)
      : tenants_(std::move(tenants)) {}

  // Compares strings only: no need for a separate thread.
  bool IsBlocking() const override { return false; }

  grpc::Status Process(const InputMetadata& metadata, grpc::AuthContext* context,
                       OutputMetadata* consumed, OutputMetadata*) override {
    if (auto path = metadata.find(":path");
        path != metadata.end() &&
        absl::StartsWith(absl::string_view(path->second.data(), path->second.size()),
                         "/grpc.health.v1.Health/")) {
      return grpc::Status::OK;
    }
    auto header = metadata.find("authorization");
    if (header == metadata.end()) {
      return grpc::Status(grpc::StatusCode::UNAUTHENTICATED, "missing bearer token");
    }
    absl::string_view value(header->second.data(), header->second.size());
    // RFC 7235: the scheme is case-insensitive.
    const Tenant* tenant = nullptr;
    if (absl::StartsWithIgnoreCase(value, "bearer ")) {
      tenant = tenants_->FindByToken(value.substr(7));
    }
    if (tenant == nullptr) {
      return grpc::Status(grpc::StatusCode::UNAUTHENTICATED, "invalid bearer token");
    }
    context->AddProperty(kTenantProperty, tenant->name);
    consumed->insert(std::make_pair(std::string(header->first.data(), header->first.size()),
                                    std::string(header->second.data(), header->second.size())));
    return grpc::Status::OK;
  }

 private:
  const std::shared_ptr<const TenantTable> tenants_;
};

}  // namespace

absl::StatusOr<ServerSecurity> MakeServerSecurity(const SecurityOptions& options) {
  const bool tls = !options.tls_cert.empty() || !options.tls_key.empty();
  if (!tls) {
    if (!options.tls_client_ca.empty()) {
      return absl::InvalidArgumentError("--tls_client_ca needs --tls_cert and --tls_key");
    }
    if (!options.auth_token_file.empty()) {
      return absl::InvalidArgumentError(
          "--auth_token_file needs TLS (--tls_cert, --tls_key): tokens must not travel in clear text");
    }
    return ServerSecurity{grpc::InsecureServerCredentials(), nullptr};
  }
  if (options.tls_cert.empty() || options.tls_key.empty()) {
    return absl::InvalidArgumentError("give both --tls_cert and --tls_key");
  }
  absl::StatusOr<std::string> cert = ReadFile(options.tls_cert, "--tls_cert");
  if (!cert.ok()) return cert.status();
  absl::StatusOr<std::string> key = ReadFile(options.tls_key, "--tls_key");
  if (!key.ok()) return key.status();
  grpc::SslServerCredentialsOptions ssl(GRPC_SSL_DONT_REQUEST_CLIENT_CERTIFICATE);
  ssl.pem_key_cert_pairs.push_back({*key, *cert});
  if (!options.tls_client_ca.empty()) {
    absl::StatusOr<std::string> ca = ReadFile(options.tls_client_ca, "--tls_client_ca");
    if (!ca.ok()) return ca.status();
    ssl.pem_root_certs = *ca;
    ssl.client_certificate_request = GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY;
  }
  ServerSecurity security{grpc::SslServerCredentials(ssl), nullptr};
  if (!options.auth_token_file.empty()) {
    absl::StatusOr<std::string> text = ReadFile(options.auth_token_file, "--auth_token_file");
    if (!text.ok()) return text.status();
    absl::StatusOr<TenantTable> tenants =
        TenantTable::Parse(*text, absl::StrCat("--auth_token_file ", options.auth_token_file));
    if (!tenants.ok()) return tenants.status();
    security.tenants = std::make_shared<const TenantTable>(*std::move(tenants));
    security.credentials->SetAuthMetadataProcessor(
        std::make_shared<BearerTokenProcessor>(security.tenants));
  }
  return security;
}

}  // namespace depth::server
