// TLS, mutual TLS and bearer tokens, with certificates made by openssl.
#include "server/service/server_credentials.h"

#include <gtest/gtest.h>

#include <grpcpp/grpcpp.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "absl/strings/str_cat.h"
#include "depth/v1/depth_service.grpc.pb.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "server/app/depth_server.h"
#include "tests/server/test_engines.h"

namespace depth::server {
namespace {

namespace fs = std::filesystem;

std::string Slurp(const fs::path& path) {
  std::ifstream in(path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

class ServerCredentialsTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::temp_directory_path() / absl::StrCat("depth_tls_", getpid()));
    fs::create_directories(*dir_);
    std::ofstream(*dir_ / "san.ext") << "subjectAltName=DNS:localhost,IP:127.0.0.1\n";
    std::ofstream(*dir_ / "tokens.txt") << "# fleet tokens\n  secret-token  \n\n"
                                           "ops-token operators 1 high  # may jump the queue\n";
    const std::string d = dir_->string();
    const std::string script = absl::StrCat(
        "cd ", d, " && ",
        "openssl req -x509 -newkey rsa:2048 -nodes -keyout ca.key -out ca.pem -days 2 -subj /CN=test-ca && ",
        "openssl req -newkey rsa:2048 -nodes -keyout server.key -out server.csr -subj /CN=localhost && ",
        "openssl x509 -req -in server.csr -CA ca.pem -CAkey ca.key -CAcreateserial -out server.pem -days 2 -extfile san.ext && ",
        "openssl req -newkey rsa:2048 -nodes -keyout client.key -out client.csr -subj /CN=robot-7 && ",
        "openssl x509 -req -in client.csr -CA ca.pem -CAkey ca.key -CAcreateserial -out client.pem -days 2");
    ASSERT_EQ(std::system((script + " > openssl.log 2>&1").c_str()), 0) << Slurp(*dir_ / "openssl.log");
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
  }

  static std::string File(const char* name) { return (*dir_ / name).string(); }

  void Start(SecurityOptions security) {
    DepthServerOptions options;
    options.host = "127.0.0.1";
    options.port = 0;
    options.metrics_port = 0;
    options.security = std::move(security);
    options.build_engines = testing::BuildWith([](const EngineContext& context) {
      PipelineEngines engines;
      engines.stereo = testing::Sgbm(context);
      return engines;
    });
    auto server = DepthServer::Start(std::move(options));
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = std::move(*server);
  }

  std::shared_ptr<grpc::Channel> TlsChannel(bool client_cert) {
    grpc::SslCredentialsOptions ssl;
    ssl.pem_root_certs = Slurp(File("ca.pem"));
    if (client_cert) {
      ssl.pem_private_key = Slurp(File("client.key"));
      ssl.pem_cert_chain = Slurp(File("client.pem"));
    }
    grpc::ChannelArguments args;
    args.SetSslTargetNameOverride("localhost");
    return grpc::CreateCustomChannel(absl::StrCat("127.0.0.1:", server_->port()),
                                     grpc::SslCredentials(ssl), args);
  }

  static grpc::Status Info(const std::shared_ptr<grpc::Channel>& channel, const std::string& token = "") {
    auto stub = depth::v1::DepthService::NewStub(channel);
    grpc::ClientContext context;
    context.set_deadline(absl::ToChronoTime(absl::Now() + absl::Seconds(10)));
    if (!token.empty()) context.AddMetadata("authorization", "Bearer " + token);
    depth::v1::ServerInfo info;
    return stub->GetServerInfo(&context, {}, &info);
  }

  static fs::path* dir_;
  std::unique_ptr<DepthServer> server_;
};

fs::path* ServerCredentialsTest::dir_ = nullptr;

TEST_F(ServerCredentialsTest, TlsServesTlsClientsOnly) {
  Start({File("server.pem"), File("server.key")});
  EXPECT_TRUE(Info(TlsChannel(false)).ok());
  auto plaintext = grpc::CreateChannel(absl::StrCat("127.0.0.1:", server_->port()),
                                       grpc::InsecureChannelCredentials());
  EXPECT_EQ(Info(plaintext).error_code(), grpc::StatusCode::UNAVAILABLE);
}

TEST_F(ServerCredentialsTest, MutualTlsRequiresAClientCertificate) {
  Start({File("server.pem"), File("server.key"), File("ca.pem")});
  EXPECT_TRUE(Info(TlsChannel(true)).ok());
  EXPECT_FALSE(Info(TlsChannel(false)).ok());
}

TEST_F(ServerCredentialsTest, BearerTokensAreCheckedButHealthStaysOpen) {
  Start({File("server.pem"), File("server.key"), "", File("tokens.txt")});
  auto channel = TlsChannel(false);
  EXPECT_EQ(Info(channel).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(Info(channel, "wrong").error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_TRUE(Info(channel, "secret-token").ok());

  auto health = grpc::health::v1::Health::NewStub(channel);
  grpc::ClientContext context;
  grpc::health::v1::HealthCheckResponse response;
  grpc::Status s = health->Check(&context, {}, &response);
  ASSERT_TRUE(s.ok()) << s.error_message();
  EXPECT_EQ(response.status(), grpc::health::v1::HealthCheckResponse::SERVING);
}

// Stereo on a tiny gray pair with `priority`, authorised by `authorization`.
grpc::Status StereoWithPriority(const std::shared_ptr<grpc::Channel>& channel,
                                const std::string& authorization, depth::v1::Priority priority) {
  auto stub = depth::v1::DepthService::NewStub(channel);
  grpc::ClientContext context;
  context.set_deadline(absl::ToChronoTime(absl::Now() + absl::Seconds(30)));
  context.AddMetadata("authorization", authorization);
  depth::v1::StereoRequest request;
  for (depth::v1::Image* image : {request.mutable_left(), request.mutable_right()}) {
    image->set_format(depth::v1::PIXEL_FORMAT_GRAY8);
    image->set_width(64);
    image->set_height(48);
    image->set_data(std::string(64 * 48, '\x40'));
  }
  request.mutable_options()->set_priority(priority);
  depth::v1::StereoResponse response;
  return stub->EstimateStereo(&context, request, &response);
}

TEST_F(ServerCredentialsTest, ATenantAsksForItsHighestClassAtMost) {
  Start({File("server.pem"), File("server.key"), "", File("tokens.txt")});
  auto channel = TlsChannel(false);
  // One-token lines keep the old meaning: NORMAL at most.
  EXPECT_TRUE(StereoWithPriority(channel, "Bearer secret-token", depth::v1::PRIORITY_NORMAL).ok());
  const grpc::Status denied =
      StereoWithPriority(channel, "Bearer secret-token", depth::v1::PRIORITY_HIGH);
  EXPECT_EQ(denied.error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_NE(denied.error_message().find("'token-"), std::string::npos) << denied.error_message();
  EXPECT_NE(denied.error_message().find("PRIORITY_HIGH"), std::string::npos);
  // The scheme is case-insensitive (RFC 7235).
  const grpc::Status high = StereoWithPriority(channel, "bearer ops-token", depth::v1::PRIORITY_HIGH);
  EXPECT_TRUE(high.ok()) << high.error_message();
  const std::string metrics = server_->metrics().Serialize();
  EXPECT_NE(metrics.find("depth_tenant_requests_total{code=\"OK\",tenant=\"operators\"} 1"),
            std::string::npos)
      << metrics;
  EXPECT_NE(metrics.find("depth_tenant_requests_total{code=\"OK\",tenant=\"other\"} 1"),
            std::string::npos);
}

TEST(SecurityOptionsTest, InconsistentOptionsAreRejected) {
  EXPECT_EQ(MakeServerSecurity({"", "", "", "tokens.txt"}).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(MakeServerSecurity({"cert.pem", ""}).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(MakeServerSecurity({"", "", "ca.pem"}).status().code(),
            absl::StatusCode::kInvalidArgument);
  absl::Status missing = MakeServerSecurity({"/no/cert.pem", "/no/key.pem"}).status();
  EXPECT_EQ(missing.code(), absl::StatusCode::kNotFound);
  EXPECT_NE(missing.message().find("/no/cert.pem"), std::string::npos);
  EXPECT_TRUE(MakeServerSecurity({}).ok());
}

}  // namespace
}  // namespace depth::server
