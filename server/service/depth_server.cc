#include "server/service/depth_server.h"

#include <algorithm>
#include <future>
#include <thread>
#include <utility>

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/health_check_service_interface.h>
#include <opencv2/core.hpp>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "server/engines/sgbm_engine.h"
#include "server/engines/stereoanywhere_engine.h"
#include "server/engines/torch_mono_engine.h"
#include "server/scheduling/memory_limit.h"
#include "server/codec/rectifier.h"

namespace depth::server {
namespace {

constexpr char kServiceName[] = "depth.v1.DepthService";
// The automatic memory budget's share of the process's limit.
constexpr double kAutoMemoryShare = 0.8;

absl::StatusOr<std::unique_ptr<StereoEngineFactory>> MakeStereoEngine(
    const DepthServerOptions& options, ServerMetrics* metrics) {
  StereoEngineKind engine = options.stereo_engine;
  if (engine == StereoEngineKind::kAuto) {
    engine = options.stereo_weights.empty() ? StereoEngineKind::kSgbm
                                            : StereoEngineKind::kStereoAnywhere;
  }
  if (engine == StereoEngineKind::kSgbm) {
    SgbmOptions sgbm;
    sgbm.on_cache_event = [metrics](CacheEvent e) { metrics->RecordCacheEvent("sgbm", e); };
    auto factory = SgbmEngineFactory::Create(sgbm);
    if (!factory.ok()) return factory.status();
    return std::unique_ptr<StereoEngineFactory>(std::move(*factory));
  }
  if (options.stereo_weights.empty()) {
    return absl::InvalidArgumentError("--stereo_engine=stereoanywhere needs --stereo_weights");
  }
  StereoAnywhereEngineOptions neural;
  neural.weights = options.stereo_weights;
  neural.compute = options.compute;
  return CreateStereoAnywhereEngine(neural);
}

// Both conventions over one loaded model; empty factories without a VFM.
absl::StatusOr<TorchMonoEngines> MakeMonoEngines(const DepthServerOptions& options) {
  if (!options.vfm.depth_anything_v2_weights.empty() && !options.vfm.torchscript_path.empty()) {
    return absl::InvalidArgumentError("give --vfm_weights or --vfm_torchscript, not both");
  }
  if (options.vfm.depth_anything_v2_weights.empty() && options.vfm.torchscript_path.empty()) {
    return TorchMonoEngines{};
  }
  TorchMonoOptions mono = options.vfm;
  mono.compute = options.compute;
  return CreateTorchMonoEngines(mono);
}

void FillIdentity(const EngineIdentity& id, depth::v1::ModelIdentity* out) {
  out->set_engine(id.engine);
  out->set_model(id.model);
  out->set_device(id.device);
  out->set_dtype(id.dtype);
}

void FillPoolInfo(const WorkerPoolOptions& pool, depth::v1::PoolInfo* out) {
  out->set_name(pool.name);
  out->set_workers(uint32_t(pool.workers));
  out->set_threads_per_worker(uint32_t(pool.threads_per_worker));
  out->set_max_batch_size(uint32_t(pool.batching.max_batch_size));
  out->set_max_queue_delay_us(uint64_t(pool.batching.max_queue_delay_us));
  out->set_max_queue(uint32_t(pool.batching.max_queue));
}

// Runs one small pair through the pipeline so that first requests do not pay
// for lazy initialisation. Without a VFM, an engine that needs mono maps gets
// synthetic ones, as a client would send.
absl::Status WarmUp(DepthPipeline& pipeline, bool engine_needs_mono, const ServiceOptions& service) {
  StereoJob job;
  cv::Mat left(64, 128, CV_8UC3);
  cv::randu(left, 0, 255);
  job.input.left_rgb = left;
  job.input.right_rgb = left.clone();
  if (engine_needs_mono && !pipeline.has_vfm()) {
    cv::Mat ramp(64, 128, CV_32F);
    for (int x = 0; x < ramp.cols; ++x) ramp.col(x).setTo(float(x) / float(ramp.cols - 1));
    job.input.mono_left = ramp;
    job.input.mono_right = ramp.clone();
  }
  job.input.iterations = int(service.limits.default_iterations);
  std::promise<absl::Status> done;
  absl::Status submitted = pipeline.SubmitStereo(
      std::move(job), [&done](absl::StatusOr<StereoJobResult> r) { done.set_value(r.status()); });
  if (!submitted.ok()) return submitted;
  return done.get_future().get();
}

}  // namespace

absl::StatusOr<StereoEngineKind> ParseStereoEngineKind(absl::string_view name) {
  for (StereoEngineKind kind :
       {StereoEngineKind::kAuto, StereoEngineKind::kSgbm, StereoEngineKind::kStereoAnywhere}) {
    if (name == StereoEngineKindName(kind)) return kind;
  }
  return absl::InvalidArgumentError(
      absl::StrCat("--stereo_engine: unknown engine '", name, "' (auto, sgbm, stereoanywhere)"));
}

std::string StereoEngineKindName(StereoEngineKind kind) {
  switch (kind) {
    case StereoEngineKind::kSgbm: return "sgbm";
    case StereoEngineKind::kStereoAnywhere: return "stereoanywhere";
    default: return "auto";
  }
}

bool AbslParseFlag(absl::string_view text, StereoEngineKind* kind, std::string* error) {
  absl::StatusOr<StereoEngineKind> parsed = ParseStereoEngineKind(text);
  if (!parsed.ok()) {
    *error = std::string(parsed.status().message());
    return false;
  }
  *kind = *parsed;
  return true;
}

std::string AbslUnparseFlag(StereoEngineKind kind) { return StereoEngineKindName(kind); }

DepthServerOptions::DepthServerOptions() {
  for (WorkerPoolOptions* pool : {&pipeline.stereo_pool, &pipeline.vfm_pool}) {
    pool->batching.max_batch_size = kAutoBatchSize;
    pool->threads_per_worker = kAutoThreads;
  }
}

namespace {

absl::Status ValidateOptions(const DepthServerOptions& options) {
  const RequestLimits& limits = options.service.limits;
  if (limits.min_iterations < 1) return absl::InvalidArgumentError("--min_iters must be >= 1");
  if (limits.max_iterations < limits.min_iterations) {
    return absl::InvalidArgumentError("--max_iters must be >= --min_iters");
  }
  if (limits.default_iterations < 1 || limits.default_iterations > limits.max_iterations) {
    return absl::InvalidArgumentError("--iters must be between 1 and --max_iters");
  }
  if (limits.image.max_pixels < 1) return absl::InvalidArgumentError("--max_pixels must be >= 1");
  if (options.max_memory_mb < 0 && options.max_memory_mb != kAutoMemoryBudget) {
    return absl::InvalidArgumentError("--max_memory_mb must be >= 0 (or -1: automatic)");
  }
  if (options.service.stream_window < 1) {
    return absl::InvalidArgumentError("--stream_window must be >= 1");
  }
  if (options.max_message_bytes < 1) {
    return absl::InvalidArgumentError("--max_message_bytes must be >= 1");
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<std::unique_ptr<DepthServer>> DepthServer::Start(DepthServerOptions options) {
  if (absl::Status s = ValidateOptions(options); !s.ok()) return s;
  std::unique_ptr<DepthServer> server(new DepthServer());
  server->metrics_ = std::make_unique<ServerMetrics>();
  if (options.metrics_port != 0) {
    absl::StatusOr<int> port =
        server->metrics_->StartExposer(options.host, std::max(0, options.metrics_port));
    if (!port.ok()) return port.status();
    server->metrics_port_ = *port;
  }

  absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> credentials =
      MakeServerCredentials(options.security);
  if (!credentials.ok()) return credentials.status();

  options.service.limits.max_response_bytes = options.max_message_bytes;
  // Remap tables of raw calibrated pairs, shared by every call.
  Rectifier::Options rectifier;
  rectifier.on_event = [metrics = server->metrics_.get()](CacheEvent e) {
    metrics->RecordRectificationCacheEvent(e);
  };
  options.service.limits.rectifier = std::make_shared<Rectifier>(std::move(rectifier));
  // Listen first, NOT_SERVING, so that probes see the server while it loads.
  auto executor = ThreadPoolExecutor::Create({options.decode_threads});
  if (!executor.ok()) return executor.status();
  server->executor_ = std::move(*executor);
  server->service_ = std::make_unique<DepthServiceImpl>(options.service, server->metrics_.get(),
                                                        server->executor_.get());
  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  builder.AddListeningPort(absl::StrCat(options.host, ":", options.port),
                           *credentials, &server->port_);
  builder.SetMaxReceiveMessageSize(int(options.max_message_bytes));
  builder.SetMaxSendMessageSize(int(options.max_message_bytes));
  builder.RegisterService(server->service_.get());
  server->server_ = builder.BuildAndStart();
  if (!server->server_ || server->port_ == 0) {
    return absl::UnavailableError(
        absl::StrCat("cannot listen on ", options.host, ":", options.port));
  }
  grpc::HealthCheckServiceInterface* health = server->server_->GetHealthCheckService();
  health->SetServingStatus(false);

  if (options.stereo_factory) {
    server->stereo_factory_ = std::move(options.stereo_factory);
  } else {
    auto stereo = MakeStereoEngine(options, server->metrics_.get());
    if (!stereo.ok()) return stereo.status();
    server->stereo_factory_ = std::move(*stereo);
  }
  if (options.mono_factory) {
    server->mono_factory_ = std::move(options.mono_factory);
  } else {
    auto mono = MakeMonoEngines(options);
    if (!mono.ok()) return mono.status();
    server->mono_factory_ = std::move(mono->stereo_vfm);
    server->estimate_mono_factory_ = std::move(mono->estimate_mono);
  }
  // The automatic settings, resolved here and nowhere else.
  if (options.max_memory_mb == kAutoMemoryBudget) {
    absl::StatusOr<int64_t> limit = ProcessMemoryLimitBytes();
    if (!limit.ok()) {
      return absl::Status(limit.status().code(),
                          absl::StrCat("--max_memory_mb: cannot find this process's memory limit (",
                                       limit.status().message(), "); set it"));
    }
    options.pipeline.memory_budget_bytes = int64_t(double(*limit) * kAutoMemoryShare);
  } else {
    options.pipeline.memory_budget_bytes = options.max_memory_mb << 20;
  }
  const bool gpu = absl::StartsWith(server->stereo_factory_->Identity().device, "cuda");
  const int cores = int(std::max(1u, std::thread::hardware_concurrency()));
  for (WorkerPoolOptions* pool : {&options.pipeline.stereo_pool, &options.pipeline.vfm_pool}) {
    if (pool->batching.max_batch_size == kAutoBatchSize) pool->batching.max_batch_size = gpu ? 4 : 1;
    if (pool->threads_per_worker == kAutoThreads) {
      pool->threads_per_worker = std::max(1, cores / std::max(1, pool->workers));
    }
  }
  auto pipeline = DepthPipeline::Create(options.pipeline, server->stereo_factory_.get(),
                                        server->mono_factory_.get(), server->metrics_.get(),
                                        server->estimate_mono_factory_.get());
  if (!pipeline.ok()) return pipeline.status();
  if (absl::Status s = WarmUp(**pipeline, server->stereo_factory_->NeedsMono(), options.service); !s.ok()) {
    return absl::Status(s.code(), absl::StrCat("warm-up failed: ", s.message()));
  }

  depth::v1::ServerInfo& info = server->info_;
  info.set_version(DEPTH_SERVICE_VERSION);
  const EngineIdentity stereo_id = server->stereo_factory_->Identity();
  FillIdentity(stereo_id, info.mutable_stereo_model());
  server->metrics_->SetModelInfo("stereo", stereo_id);
  if (server->mono_factory_) {
    const EngineIdentity vfm_id = server->mono_factory_->Identity();
    FillIdentity(vfm_id, info.mutable_vfm_model());
    info.set_vfm_encoder(vfm_id.encoder);
    server->metrics_->SetModelInfo("vfm", vfm_id);
    // A TorchScript VFM has one convention, its own, for both uses.
    const EngineIdentity mono_id =
        server->estimate_mono_factory_ ? server->estimate_mono_factory_->Identity() : vfm_id;
    info.set_stereo_vfm_convention(vfm_id.convention.empty() ? vfm_id.engine : vfm_id.convention);
    info.set_mono_convention(mono_id.convention.empty() ? mono_id.engine : mono_id.convention);
  }
  info.set_vfm_input_size(uint32_t(options.vfm.input_size));
  info.set_default_iterations(options.service.limits.default_iterations);
  info.set_min_iterations(options.service.limits.min_iterations);
  info.set_max_iterations(options.service.limits.max_iterations);
  info.set_max_pixels(options.service.limits.image.max_pixels);
  info.set_max_message_bytes(uint64_t(options.max_message_bytes));
  info.set_stream_window(options.service.stream_window);
  // Admission: the budget and the largest full-scale 16:9 pair at the
  // server's default vol_downsample.
  if ((*pipeline)->memory_budget_bytes() > 0) {
    info.set_memory_budget_bytes(uint64_t((*pipeline)->memory_budget_bytes()));
    StereoInput defaults;
    defaults.vol_downsample = int(options.service.limits.default_vol_downsample);
    const LargestFit largest = (*pipeline)->LargestFullScale(16, 9, defaults);
    info.set_max_full_scale_pixels(uint64_t(largest.pixels()));
    info.set_max_full_scale_width(uint32_t(largest.width));
    info.set_max_full_scale_height(uint32_t(largest.height));
  }
  FillPoolInfo(options.pipeline.stereo_pool, info.add_pools());
  if (server->mono_factory_) FillPoolInfo(options.pipeline.vfm_pool, info.add_pools());

  server->metrics_->WatchMemory(&(*pipeline)->memory());
  server->service_->SetReady(std::move(*pipeline), info);
  health->SetServingStatus(true);
  health->SetServingStatus(kServiceName, true);
  return server;
}

void DepthServer::Shutdown(absl::Duration drain_timeout, absl::Duration lame_duck) {
  if (shut_down_) return;
  shut_down_ = true;
  const absl::Time deadline = absl::Now() + drain_timeout;
  if (grpc::HealthCheckServiceInterface* health = server_->GetHealthCheckService()) {
    health->SetServingStatus(false);
  }
  service_->StartDraining();
  absl::SleepFor(std::min(lame_duck, drain_timeout));
  server_->Shutdown(absl::ToChronoTime(deadline));
  metrics_->WatchMemory(nullptr);  // the service's pipeline owns the budget
  service_->Stop();
}

DepthServer::~DepthServer() {
  if (server_) Shutdown(absl::Seconds(5));
}

}  // namespace depth::server
