// A running depth server, the composition root: gRPC (DepthService, health,
// reflection) plus the metrics endpoint, the executor, and the model
// repository whose versions each own a pipeline with the engines its
// EngineBuilder made. main.cc wraps it with flags and signals and builds the
// real engines (engine_builder.h); tests start it in-process with fakes.
// LibTorch-free.
//
// Start blocks while models load and warm up; health reports NOT_SERVING
// until then and after Shutdown begins. Its errors: INVALID_ARGUMENT naming
// the flag of a bad option, UNAVAILABLE when it cannot listen, and the
// default model's load error (the engine builder's, warm-up's).
#ifndef DEPTH_SERVER_APP_DEPTH_SERVER_H_
#define DEPTH_SERVER_APP_DEPTH_SERVER_H_

#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "server/app/engine_config.h"
#include "server/base/clock.h"
#include "server/engine_api/compute_options.h"
#include "server/engines/torch_mono_engine.h"
#include "server/models/model_repository.h"
#include "server/scheduling/depth_pipeline.h"
#include "server/scheduling/executor.h"
#include "server/scheduling/idle_watch.h"
#include "server/service/depth_service.h"
#include "server/service/health_service.h"
#include "server/service/open_call_limit.h"
#include "server/service/server_credentials.h"
#include "server/service/server_metrics.h"

namespace grpc {
class Server;
}

namespace depth::server {

// Batch size and intra-op threads left at this are chosen at start from the
// engine's device and the machine's cores (DepthServer::Start).
inline constexpr size_t kAutoBatchSize = 0;
inline constexpr int kAutoThreads = 0;
// max_memory_mb at this is 80% of the memory the process may use (its
// cgroup limit, else MemTotal), and on a CUDA device no more than 80% of what
// the device has left once the models are loaded (LimitBudgetToDevice).
inline constexpr int64_t kAutoMemoryBudget = -1;

// What an engine builder may use besides the options; outlives the engines.
struct EngineContext {
  ServerMetrics* metrics = nullptr;
  const Clock* clock = nullptr;
};

// gRPC's own resource limits, so that one connection cannot hold the
// server's memory or streams. Each 0 turns its limit off.
struct TransportLimits {
  // Memory gRPC may use for its buffers (incoming messages included): the
  // resource quota. Must hold one largest message.
  int64_t memory_mb = 1024;
  // HTTP/2 streams (calls) one connection may have open at once, advertised
  // in SETTINGS_MAX_CONCURRENT_STREAMS: more wait in the client.
  int max_concurrent_streams = 100;
  // A connection without a call open this long is closed (GOAWAY).
  int max_connection_idle_s = 600;
  // Connections are closed this long after they opened (GOAWAY: clients
  // reconnect, which also rebalances them) ... 0 = never: the default, since
  // a robot's stream runs for hours and ends with its connection (streams
  // do not resume on a new one yet).
  int max_connection_age_s = 0;
  // ... after calls still open get this long to finish.
  int max_connection_age_grace_s = 600;
  // Keepalive enforcement: a client pinging more often than this (with no
  // call open, or beyond HTTP/2's allowance) is a strike; two strikes close
  // its connection. Lets depthctl's and the Python client's keepalive_ms of
  // 10000 and more through, pings with no call open included (0: gRPC's
  // default, 5 minutes, and pings with no call open are strikes).
  int min_ping_interval_ms = 10000;
  // Calls and streams open at once server-wide (DepthService's unary calls
  // and streams, health Watch streams): beyond it RESOURCE_EXHAUSTED, so
  // that idle streams over many connections cannot grow memory without
  // bound: each open call holds about 20 KB (5,000 idle streams uncapped
  // grew the resident size by 100 MB here; 500 held and 4,500 refused, by
  // 12-28 MB). 0 = no cap.
  int max_open_calls = 500;
};

struct DepthServerOptions;
// Makes the engines `options` name (engine_builder.h's BuildEngines, or a
// test's fakes).
using EngineBuilder = std::function<absl::StatusOr<PipelineEngines>(
    const DepthServerOptions& options, const EngineContext& context)>;

// The whole server configuration; each default is written here or in the
// Options struct it comes from, and depth_server's flags only map onto it.
struct DepthServerOptions {
  DepthServerOptions();
  // gRPC listening address; port 0 picks a free one (see DepthServer::port()).
  std::string host = "0.0.0.0";
  int port = 50051;
  // Metrics on this port; 0 disables the endpoint, -1 picks a free port
  // (metrics_port() tells which).
  int metrics_port = 9464;
  // The metrics endpoint's address; empty: `host`. It has no TLS or token,
  // so 127.0.0.1 (or a private interface) keeps it off the network.
  std::string metrics_host;
  // Its connections at once and each one's whole-life deadline.
  MetricsHttpServer::Options metrics;
  StereoEngineKind stereo_engine = StereoEngineKind::kAuto;
  // Official Stereo Anywhere checkpoint; sets the engine under kAuto.
  std::string stereo_weights;
  // SGBM's search range in pixels for requests giving none; 0: a quarter of
  // the width (SgbmOptions).
  int sgbm_max_disparity = 0;
  // The monocular model: Depth Anything v2 weights or any TorchScript VFM
  // (files, input size); none loaded when both paths are empty.
  TorchMonoOptions vfm;
  // Device and precision of both native networks.
  ComputeOptions compute;
  // TLS, mutual TLS and bearer tokens; plaintext by default.
  SecurityOptions security;
  // Largest gRPC message in either direction (at most INT_MAX: gRPC's int).
  int64_t max_message_bytes = 64ll << 20;
  TransportLimits transport;
  // A pool's batching.max_batch_size of kAutoBatchSize (the default here)
  // picks it from the engine's device: 1 on the CPU (a batch only loses the
  // VFM / stereo overlap there: measured slower per request), 4 on a GPU;
  // threads_per_worker of kAutoThreads (the default) is cores / workers;
  // every worker warms up at 640x480 (warm_up.sizes).
  PipelineOptions pipeline;
  ServiceOptions service;
  // The executor decoding requests and completing responses off gRPC's
  // threads and the compute workers (threads, queue bound).
  ThreadPoolExecutor::Options executor;
  // Memory admission's budget in MiB for the batches computing at once;
  // 0 disables admission. Resolved into pipeline.memory_budget_bytes.
  int64_t max_memory_mb = kAutoMemoryBudget;
  // Once no call or stream frame has been in flight for this long, the
  // server runs `return_memory` (main.cc: malloc_trim, model/host_memory.h),
  // so that a spike's freed memory goes back to the system while a busy
  // server keeps it for speed. 0 = never.
  absl::Duration return_memory_after_idle = absl::Seconds(30);
  // null: nothing to run.
  std::function<void()> return_memory;
  // Required: makes the engines (stereo_engine, stereo_weights,
  // sgbm_max_disparity, vfm, compute above are its to read), once per model
  // version, with each repository model's model.pbtxt applied.
  EngineBuilder build_engines;
  // The model repository: one folder per model holding a model.pbtxt
  // (README "Model repository"); empty: one model named "default" made of
  // the options above.
  std::string model_repository;
  // The model of requests naming none; empty: the repository's only model.
  std::string default_model;
  // Rescans the repository (or the default model's files) this often for
  // changed versions; 0 = only on ReloadModels (SIGHUP).
  int model_poll_s = 10;
  // Every time of the server is read on it; null = RealClock::Get(). Must
  // outlive the server.
  const Clock* clock = nullptr;
};

class DepthServer {
 public:
  static absl::StatusOr<std::unique_ptr<DepthServer>> Start(DepthServerOptions options);
  ~DepthServer();

  int port() const { return port_; }
  int metrics_port() const { return metrics_port_; }
  ServerMetrics& metrics() { return *metrics_; }
  // The default model's, as it started.
  const depth::v1::ServerInfo& info() const { return info_; }
  ModelRepository& models() { return *models_; }

  // Rescans the models and loads what changed (retrying failed versions) on
  // the repository's thread; returns at once.
  void ReloadModels() { models_->RequestReload(); }

  // Health turns NOT_SERVING and new calls are refused with UNAVAILABLE; for
  // `lame_duck` the transport stays open so that calls in flight to this
  // server are refused (and retried elsewhere) rather than cancelled by the
  // transport's shutdown; then accepted calls get the rest of `drain_timeout`
  // to finish (then they are cancelled), and the pools stop. Blocks.
  void Shutdown(absl::Duration drain_timeout, absl::Duration lame_duck = absl::ZeroDuration());

 private:
  DepthServer() = default;
  // The executor, the service and the gRPC server, listening NOT_SERVING;
  // completes options.service.limits (response bound, rectifier).
  absl::Status StartGrpc(DepthServerOptions& options);
  // The model repository (or the flags' one model), every model loaded.
  absl::Status StartModels(const DepthServerOptions& options);
  // One version of `source`: engines, pipeline, warm-up, what it reports.
  absl::StatusOr<LoadedModel> LoadModel(const DepthServerOptions& options,
                                        const ModelSource& source);
  // On a CUDA device a batch's memory is the device's: the automatic budget
  // is lowered to kAutoMemoryShare of what the device has left for batches
  // once `pipeline` (a model just loaded and warmed up) is on it. Each load
  // can lower it, none raises it.
  void LimitBudgetToDevice(const DepthPipeline& pipeline);

  const Clock* clock_ = nullptr;
  std::unique_ptr<ServerMetrics> metrics_;
  // Outlives the service, whose calls run their decoding and completion on
  // it, and the repository, whose versions' calls complete on it.
  std::unique_ptr<ThreadPoolExecutor> executor_;
  // Every version's pipeline reserves in it; outlives the repository.
  std::unique_ptr<MemoryBudget> memory_;
  // Told of the service's work; outlives it.
  std::unique_ptr<IdleWatch> idle_watch_;
  // Shared by the service and health; outlive the gRPC server.
  std::unique_ptr<OpenCallLimit> open_calls_;
  std::unique_ptr<HealthService> health_;
  std::unique_ptr<DepthServiceImpl> service_;
  // The versions own the pipelines, which own the engines. Destroyed after
  // the gRPC server has shut down, before the service.
  std::unique_ptr<ModelRepository> models_;
  std::unique_ptr<grpc::Server> server_;
  depth::v1::ServerInfo info_;
  int port_ = 0;
  int metrics_port_ = 0;
  bool shut_down_ = false;
};

}  // namespace depth::server

#endif  // DEPTH_SERVER_APP_DEPTH_SERVER_H_
