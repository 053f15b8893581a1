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
    std::ofstream(*dir_ / "tokens.txt") << "# fleet tokens\n  secret-token  \n\n";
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

TEST(SecurityOptionsTest, InconsistentOptionsAreRejected) {
  EXPECT_EQ(MakeServerCredentials({"", "", "", "tokens.txt"}).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(MakeServerCredentials({"cert.pem", ""}).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(MakeServerCredentials({"", "", "ca.pem"}).status().code(),
            absl::StatusCode::kInvalidArgument);
  absl::Status missing = MakeServerCredentials({"/no/cert.pem", "/no/key.pem"}).status();
  EXPECT_EQ(missing.code(), absl::StatusCode::kNotFound);
  EXPECT_NE(missing.message().find("/no/cert.pem"), std::string::npos);
  EXPECT_TRUE(MakeServerCredentials({}).ok());
}

}  // namespace
}  // namespace depth::server
