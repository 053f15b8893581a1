// An in-process DepthService test double on a loopback port: deterministic
// maps, echoed tags, scripted failures, and the standard health service.
#ifndef DEPTH_TESTS_CLIENT_FAKE_DEPTH_SERVICE_H_
#define DEPTH_TESTS_CLIENT_FAKE_DEPTH_SERVICE_H_

#include <condition_variable>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <grpcpp/security/server_credentials.h>
#include <grpcpp/server.h>
#include <opencv2/core/mat.hpp>

#include "depth/v1/depth_service.grpc.pb.h"

namespace depth::client::testing {

// Maps of a w x h request: disparity 1 + x % 16, confidence 0.25 on even
// columns and 0.75 on odd ones, mono maps x / w (left) and y / h (right);
// scaled mono maps are 10 x the mono maps (the client's when it sent them);
// depth focal_baseline / disparity; disparity_right disparity + 0.5,
// stereo_confidence half the confidence. With a calibration (a stream's
// first frame's): depth fx |T| / (d + doffs) and the points of a pinhole
// camera at the left intrinsics, plus an identity rectification for a raw
// calibration.
class FakeDepthService final : public v1::DepthService::Service {
 public:
  static cv::Mat Disparity(int width, int height);
  static cv::Mat Confidence(int width, int height);
  static cv::Mat MonoLeft(int width, int height);
  static cv::Mat MonoRight(int width, int height);

  // The next `count` calls of any method fail with `code` and `message`.
  void FailNext(int count, grpc::StatusCode code, const std::string& message);
  // Unary calls wait this long (or until cancelled) before answering.
  void SetDelayMs(int delay_ms);
  // Streams answer only the first `count` frames until allowed more; < 0 = all.
  void AllowStreamAnswers(int count);

  int calls() const;
  // Frames read from streams so far.
  int stream_frames() const;
  // Stereo requests of unary calls, and each call's authorization and
  // depth-client-id metadata ("" when absent).
  std::vector<v1::StereoRequest> stereo_requests() const;
  // Every frame read from streams, in order.
  std::vector<v1::StereoRequest> stream_requests() const;
  std::vector<std::string> authorizations() const;
  std::vector<std::string> client_ids() const;

  grpc::Status EstimateStereo(grpc::ServerContext* context, const v1::StereoRequest* request,
                              v1::StereoResponse* response) override;
  grpc::Status EstimateMono(grpc::ServerContext* context, const v1::MonoRequest* request,
                            v1::MonoResponse* response) override;
  grpc::Status StreamStereo(
      grpc::ServerContext* context,
      grpc::ServerReaderWriter<v1::StereoResponse, v1::StereoRequest>* stream) override;
  grpc::Status GetServerInfo(grpc::ServerContext* context, const v1::ServerInfoRequest* request,
                             v1::ServerInfo* info) override;

 private:
  // Counts the call, records its metadata; the scripted failure if any.
  grpc::Status BeginCall(grpc::ServerContext* context);
  void Delay(grpc::ServerContext* context) const;

  mutable std::mutex mu_;
  std::condition_variable stream_gate_;
  int calls_ = 0;
  int failures_left_ = 0;
  grpc::StatusCode failure_code_ = grpc::StatusCode::OK;
  std::string failure_message_;
  int delay_ms_ = 0;
  int stream_answers_allowed_ = -1;
  int stream_frames_ = 0;
  std::vector<v1::StereoRequest> stereo_requests_;
  std::vector<v1::StereoRequest> stream_requests_;
  std::vector<std::string> authorizations_;
  std::vector<std::string> client_ids_;
};

// A gRPC server on 127.0.0.1 with a port picked by gRPC, serving the fake and
// grpc.health.v1 (SERVING). Shuts down on destruction.
class FakeServer {
 public:
  explicit FakeServer(std::shared_ptr<grpc::ServerCredentials> credentials =
                          grpc::InsecureServerCredentials());
  ~FakeServer();

  const std::string& address() const { return address_; }
  FakeDepthService& service() { return service_; }
  void SetServing(bool serving);

 private:
  FakeDepthService service_;
  std::unique_ptr<grpc::Server> server_;
  std::string address_;
};

// A file of testdata/tls/ (test CA, server and client certificates).
std::string TlsFile(const std::string& name);

// Server credentials (server.pem, for depth-server.test) that require client
// certificates signed by the test CA.
std::shared_ptr<grpc::ServerCredentials> MutualTlsCredentials();

}  // namespace depth::client::testing

#endif  // DEPTH_TESTS_CLIENT_FAKE_DEPTH_SERVICE_H_
