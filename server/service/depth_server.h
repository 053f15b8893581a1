// A running depth server: gRPC (DepthService, health, reflection) plus the
// metrics endpoint, the engines it was configured with and their pools.
// main.cc wraps it with flags and signals; tests start it in-process.
//
// Start blocks while models load and warm up; health reports NOT_SERVING
// until then and after Shutdown begins.
#ifndef DEPTH_SERVER_SERVICE_DEPTH_SERVER_H_
#define DEPTH_SERVER_SERVICE_DEPTH_SERVER_H_

#include <cstdint>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "server/scheduling/depth_pipeline.h"
#include "server/service/depth_service.h"
#include "server/engines/engine.h"
#include "server/service/server_credentials.h"
#include "server/service/server_metrics.h"

namespace grpc {
class Server;
}

namespace depth::server {

struct DepthServerOptions {
  // gRPC listening address; port 0 picks a free one (see DepthServer::port()).
  std::string host = "0.0.0.0";
  int port = 50051;
  // Metrics on this port (same host); 0 disables the endpoint, -1 picks a
  // free port (metrics_port() tells which).
  int metrics_port = 9464;
  // "auto" (stereoanywhere when stereo_weights is set, else sgbm), "sgbm",
  // "stereoanywhere".
  std::string stereo_engine = "auto";
  std::string stereo_weights;
  std::string vfm_weights;      // Depth Anything v2 .pth
  std::string vfm_torchscript;  // any TorchScript VFM (see README)
  int vfm_input_size = 518;
  std::string device = "cpu";
  // Precision of both native networks: "fp32", "bf16" or "fp16" (CUDA); see
  // StereoAnywhereEngineOptions and TorchMonoOptions.
  std::string precision = "fp32";
  // TLS, mutual TLS and bearer tokens; plaintext by default.
  SecurityOptions security;
  // Largest gRPC message in either direction.
  int64_t max_message_bytes = 64ll << 20;
  // A pool's batching.max_batch_size of 0 picks it from the engine's device:
  // 1 on the CPU (a batch only loses the VFM / stereo overlap there: measured
  // slower per request), 4 on a GPU.
  PipelineOptions pipeline;
  ServiceOptions service;
  // Tests inject engines; when set they replace the configured ones.
  std::unique_ptr<StereoEngineFactory> stereo_factory;
  std::unique_ptr<MonoEngineFactory> mono_factory;
};

class DepthServer {
 public:
  static absl::StatusOr<std::unique_ptr<DepthServer>> Start(DepthServerOptions options);
  ~DepthServer();

  int port() const { return port_; }
  int metrics_port() const { return metrics_port_; }
  ServerMetrics& metrics() { return *metrics_; }
  const depth::v1::ServerInfo& info() const { return info_; }

  // Health turns NOT_SERVING and new calls are refused with UNAVAILABLE; for
  // `lame_duck` the transport stays open so that calls in flight to this
  // server are refused (and retried elsewhere) rather than cancelled by the
  // transport's shutdown; then accepted calls get the rest of `drain_timeout`
  // to finish (then they are cancelled), and the pools stop. Blocks.
  void Shutdown(absl::Duration drain_timeout, absl::Duration lame_duck = absl::ZeroDuration());

 private:
  DepthServer() = default;

  std::unique_ptr<ServerMetrics> metrics_;
  std::unique_ptr<StereoEngineFactory> stereo_factory_;
  std::unique_ptr<MonoEngineFactory> mono_factory_;
  std::unique_ptr<DepthServiceImpl> service_;
  std::unique_ptr<grpc::Server> server_;
  depth::v1::ServerInfo info_;
  int port_ = 0;
  int metrics_port_ = 0;
  bool shut_down_ = false;
};

}  // namespace depth::server

#endif  // DEPTH_SERVER_SERVICE_DEPTH_SERVER_H_
