#include "server/app/depth_server.h"

#include <algorithm>
#include <climits>
#include <cstdio>
#include <map>
#include <thread>
#include <utility>

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/resource_quota.h>
#include <opencv2/core.hpp>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "server/codec/image_decoding.h"
#include "server/codec/rectifier.h"
#include "server/models/model_config.h"
#include "server/scheduling/process_limits.h"

namespace depth::server {
namespace {

constexpr char kServiceName[] = "depth.v1.DepthService";
// The one model of a server started without --model_repository.
constexpr char kFlagsModelName[] = "default";
// The automatic memory budget's share of the process's limit.
constexpr double kAutoMemoryShare = 0.8;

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

}  // namespace

DepthServerOptions::DepthServerOptions() {
  for (WorkerPoolOptions* pool : {&pipeline.stereo_pool, &pipeline.vfm_pool}) {
    pool->batching.max_batch_size = kAutoBatchSize;
    pool->threads_per_worker = kAutoThreads;
  }
  // VGA, what most robot stereo cameras send.
  pipeline.warm_up.sizes = {cv::Size(640, 480)};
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
  if (limits.image.max_pixels < 1 || limits.image.max_pixels > kMaxPixelsLimit) {
    return absl::InvalidArgumentError(
        absl::StrCat("--max_pixels must be between 1 and ", kMaxPixelsLimit,
                     " (the decoder's int arithmetic)"));
  }
  if (limits.image.max_jpeg_scans < 1) {
    return absl::InvalidArgumentError("--max_jpeg_scans must be >= 1");
  }
  if (options.max_memory_mb < 0 && options.max_memory_mb != kAutoMemoryBudget) {
    return absl::InvalidArgumentError("--max_memory_mb must be >= 0 (or -1: automatic)");
  }
  if (options.service.stream_window < 1) {
    return absl::InvalidArgumentError("--stream_window must be >= 1");
  }
  // gRPC holds the limit in an int.
  if (options.max_message_bytes < 1 || options.max_message_bytes > INT_MAX) {
    return absl::InvalidArgumentError(absl::StrCat(
        "--max_message_bytes must be between 1 and ", INT_MAX, " (the largest gRPC holds)"));
  }
  const TransportLimits& transport = options.transport;
  const int64_t message_mb = (options.max_message_bytes + (1 << 20) - 1) >> 20;
  if (transport.memory_mb < 0 || (transport.memory_mb > 0 && transport.memory_mb < message_mb)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "--grpc_memory_mb must be 0 (no quota) or hold one --max_message_bytes (",
        message_mb, " MiB)"));
  }
  const struct {
    const char* flag;
    int64_t value;
  } non_negative[] = {
      {"--max_concurrent_streams", transport.max_concurrent_streams},
      {"--max_connection_idle_s", transport.max_connection_idle_s},
      {"--max_connection_age_s", transport.max_connection_age_s},
      {"--max_connection_age_grace_s", transport.max_connection_age_grace_s},
      {"--min_ping_interval_ms", transport.min_ping_interval_ms},
      {"--max_open_calls", transport.max_open_calls},
  };
  for (const auto& v : non_negative) {
    // Seconds become gRPC's int milliseconds.
    if (v.value < 0 || v.value > INT_MAX / 1000) {
      return absl::InvalidArgumentError(
          absl::StrCat(v.flag, " must be between 0 and ", INT_MAX / 1000));
    }
  }
  if (options.metrics_port != 0 && options.metrics.max_connections < 1) {
    return absl::InvalidArgumentError("--metrics_connections must be >= 1");
  }
  if (options.metrics_port != 0 && options.metrics.connection_timeout <= absl::ZeroDuration()) {
    return absl::InvalidArgumentError("--metrics_timeout_s must be > 0");
  }
  if (options.service.stream_idle_timeout < absl::ZeroDuration()) {
    return absl::InvalidArgumentError("--stream_idle_timeout_s must be >= 0");
  }
  if (options.return_memory_after_idle < absl::ZeroDuration()) {
    return absl::InvalidArgumentError("--return_memory_after_idle_s must be >= 0");
  }
  if (options.executor.threads < 1) {
    return absl::InvalidArgumentError("--decode_threads must be >= 1");
  }
  if (options.executor.max_queued < 1) {
    return absl::InvalidArgumentError("--max_queued_decodes must be >= 1");
  }
  if (!options.build_engines) {
    return absl::InvalidArgumentError("DepthServerOptions.build_engines: required");
  }
  return absl::OkStatus();
}

// The automatic settings, resolved here and nowhere else: the memory budget
// from the process's limit (once per server), batch sizes from each model's
// stereo engine's device, intra-op threads from the cores.
absl::StatusOr<int64_t> ResolveMemoryBudget(const DepthServerOptions& options) {
  if (options.max_memory_mb != kAutoMemoryBudget) return options.max_memory_mb << 20;
  absl::StatusOr<int64_t> limit = ProcessMemoryLimitBytes();
  if (!limit.ok()) {
    return absl::Status(limit.status().code(),
                        absl::StrCat("--max_memory_mb: cannot find this process's memory limit (",
                                     limit.status().message(), "); set it"));
  }
  return int64_t(double(*limit) * kAutoMemoryShare);
}

void ResolvePools(const ComputeDevice& stereo_device, PipelineOptions& pipeline) {
  const int cores =
      ProcessCpuLimit(int(std::max(1u, std::thread::hardware_concurrency())));
  for (WorkerPoolOptions* pool : {&pipeline.stereo_pool, &pipeline.vfm_pool}) {
    if (pool->batching.max_batch_size == kAutoBatchSize) {
      pool->batching.max_batch_size = stereo_device.is_cuda() ? 4 : 1;
    }
    if (pool->threads_per_worker == kAutoThreads) {
      pool->threads_per_worker = std::max(1, cores / std::max(1, pool->workers));
    }
  }
}

// A repository model's model.pbtxt over the server's options.
absl::Status ApplyModelConfig(const depth::v1::ModelConfig& config, DepthServerOptions& options) {
  absl::StatusOr<StereoEngineKind> engine = ParseStereoEngineKind(config.engine());
  if (!engine.ok()) return engine.status();
  options.stereo_engine = *engine;
  options.stereo_weights = config.stereo_weights();
  options.sgbm_max_disparity = int(config.max_disparity());
  options.vfm.depth_anything_v2_weights.clear();
  options.vfm.torchscript_path.clear();
  if (!config.vfm_weights().empty()) {
    (IsTorchScriptVfm(config.vfm_weights()) ? options.vfm.torchscript_path
                                            : options.vfm.depth_anything_v2_weights) =
        config.vfm_weights();
  }
  if (!config.precision().empty()) {
    // ParseModelConfig checked the name.
    options.compute.precision = *model::PrecisionNamed(config.precision());
  }
  RequestLimits& limits = options.service.limits;
  if (config.default_iterations() != 0) {
    if (config.default_iterations() > limits.max_iterations) {
      return absl::InvalidArgumentError(absl::StrCat(
          "default_iterations: ", config.default_iterations(), " exceeds --max_iters (",
          limits.max_iterations, ")"));
    }
    limits.default_iterations = config.default_iterations();
  }
  if (config.has_vol_downsample()) {
    if (config.vol_downsample() > limits.max_vol_downsample) {
      return absl::InvalidArgumentError(absl::StrCat("vol_downsample: at most ",
                                                     limits.max_vol_downsample));
    }
    limits.default_vol_downsample = config.vol_downsample();
  }
  return absl::OkStatus();
}

// The flags' model as a repository scan sees it: its version covers the
// engine settings and the weight files they name.
absl::StatusOr<std::map<std::string, ModelSource>> ScanFlagsModel(
    const DepthServerOptions& options, Fingerprinter& fingerprints) {
  ModelSource source;
  source.name = kFlagsModelName;
  source.from_flags = true;
  std::vector<std::string> files;
  for (const std::string* path : {&options.stereo_weights, &options.vfm.depth_anything_v2_weights,
                                  &options.vfm.torchscript_path}) {
    if (!path->empty()) files.push_back(*path);
  }
  const std::string settings =
      absl::StrCat("engine=", StereoEngineKindName(options.stereo_engine),
                   " precision=", model::PrecisionName(options.compute.precision),
                   " vfm_input_size=", options.vfm.input_size);
  absl::StatusOr<std::string> version = fingerprints.Version(settings, files, &source.files_bytes);
  if (version.ok()) {
    source.version = *std::move(version);
  } else {
    source.error = version.status();
  }
  std::map<std::string, ModelSource> models;
  models.emplace(source.name, std::move(source));
  return models;
}

void ApplyTransportLimits(const TransportLimits& limits, grpc::ServerBuilder& builder) {
  if (limits.memory_mb > 0) {
    grpc::ResourceQuota quota("depth_server");
    quota.Resize(size_t(limits.memory_mb) << 20);
    builder.SetResourceQuota(quota);
  }
  if (limits.max_concurrent_streams > 0) {
    builder.AddChannelArgument(GRPC_ARG_MAX_CONCURRENT_STREAMS, limits.max_concurrent_streams);
  }
  if (limits.max_connection_idle_s > 0) {
    builder.AddChannelArgument(GRPC_ARG_MAX_CONNECTION_IDLE_MS,
                               limits.max_connection_idle_s * 1000);
  }
  if (limits.max_connection_age_s > 0) {
    builder.AddChannelArgument(GRPC_ARG_MAX_CONNECTION_AGE_MS, limits.max_connection_age_s * 1000);
    builder.AddChannelArgument(GRPC_ARG_MAX_CONNECTION_AGE_GRACE_MS,
                               limits.max_connection_age_grace_s > 0
                                   ? limits.max_connection_age_grace_s * 1000
                                   : INT_MAX);
  }
  if (limits.min_ping_interval_ms > 0) {
    builder.AddChannelArgument(GRPC_ARG_HTTP2_MIN_RECV_PING_INTERVAL_WITHOUT_DATA_MS,
                               limits.min_ping_interval_ms);
    builder.AddChannelArgument(GRPC_ARG_HTTP2_MAX_PING_STRIKES, 2);
    builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_PERMIT_WITHOUT_CALLS, 1);
  }
}

// What GetServerInfo reports: identities, limits, pools and admission.
depth::v1::ServerInfo BuildServerInfo(const DepthServerOptions& options,
                                      const DepthPipeline& pipeline, const ModelSource& model) {
  depth::v1::ServerInfo info;
  info.set_version(DEPTH_SERVICE_VERSION);
  FillIdentity(pipeline.stereo_engine().Identity(), info.mutable_stereo_model());
  info.mutable_stereo_model()->set_name(model.name);
  info.mutable_stereo_model()->set_version(model.version);
  if (const MonoEngineFactory* vfm = pipeline.vfm_engine()) {
    const EngineIdentity vfm_id = vfm->Identity();
    FillIdentity(vfm_id, info.mutable_vfm_model());
    info.mutable_vfm_model()->set_name(model.name);
    info.mutable_vfm_model()->set_version(model.version);
    info.set_vfm_encoder(vfm_id.encoder);
    // A TorchScript VFM has one convention, its own, for both uses.
    const EngineIdentity mono_id = pipeline.estimate_mono_engine()->Identity();
    info.set_stereo_vfm_convention(vfm_id.convention.empty() ? vfm_id.engine : vfm_id.convention);
    info.set_mono_convention(mono_id.convention.empty() ? mono_id.engine : mono_id.convention);
  }
  const RequestLimits& limits = options.service.limits;
  info.set_vfm_input_size(uint32_t(options.vfm.input_size));
  info.set_default_iterations(limits.default_iterations);
  info.set_min_iterations(limits.min_iterations);
  info.set_max_iterations(limits.max_iterations);
  info.set_max_pixels(limits.image.max_pixels);
  info.set_max_message_bytes(uint64_t(options.max_message_bytes));
  info.set_stream_window(options.service.stream_window);
  // Admission: the budget and the largest full-scale 16:9 pair at the
  // server's default vol_downsample.
  if (pipeline.memory_budget_bytes() > 0) {
    info.set_memory_budget_bytes(uint64_t(pipeline.memory_budget_bytes()));
    StereoInput defaults;
    defaults.vol_downsample = int(limits.default_vol_downsample);
    const LargestFit largest = pipeline.LargestFullScale(16, 9, defaults);
    info.set_max_full_scale_pixels(uint64_t(largest.pixels()));
    info.set_max_full_scale_width(uint32_t(largest.width));
    info.set_max_full_scale_height(uint32_t(largest.height));
  }
  FillPoolInfo(options.pipeline.stereo_pool, info.add_pools());
  if (pipeline.has_vfm()) FillPoolInfo(options.pipeline.vfm_pool, info.add_pools());
  return info;
}

}  // namespace

absl::StatusOr<std::unique_ptr<DepthServer>> DepthServer::Start(DepthServerOptions options) {
  if (absl::Status s = ValidateOptions(options); !s.ok()) return s;
  std::unique_ptr<DepthServer> server(new DepthServer());
  const Clock& clock = options.clock ? *options.clock : RealClock::Get();
  server->clock_ = &clock;
  server->metrics_ = std::make_unique<ServerMetrics>();
  if (options.metrics_port != 0) {
    absl::StatusOr<int> port = server->metrics_->StartExposer(
        options.metrics_host.empty() ? options.host : options.metrics_host,
        std::max(0, options.metrics_port), options.metrics);
    if (!port.ok()) return port.status();
    server->metrics_port_ = *port;
  }
  // Listen first, NOT_SERVING, so that probes see the server while it loads.
  if (absl::Status s = server->StartGrpc(options); !s.ok()) return s;
  absl::StatusOr<int64_t> budget = ResolveMemoryBudget(options);
  if (!budget.ok()) return budget.status();
  server->memory_ = std::make_unique<MemoryBudget>(*budget);
  if (absl::Status s = server->StartModels(options); !s.ok()) return s;

  absl::StatusOr<ModelLease> default_model = server->models_->Acquire("");
  if (!default_model.ok()) return default_model.status();
  server->info_ = (*default_model)->loaded.info;
  const DepthPipeline& pipeline = *(*default_model)->loaded.pipeline;
  server->metrics_->SetModelInfo("stereo", pipeline.stereo_engine().Identity());
  if (const MonoEngineFactory* vfm = pipeline.vfm_engine()) {
    server->metrics_->SetModelInfo("vfm", vfm->Identity());
  }
  default_model->reset();
  server->metrics_->WatchMemory(server->memory_.get());
  server->service_->SetReady(server->models_.get());
  server->health_->SetServing(true);
  return server;
}

absl::StatusOr<LoadedModel> DepthServer::LoadModel(const DepthServerOptions& base,
                                                   const ModelSource& source) {
  DepthServerOptions options = base;
  if (!source.from_flags) {
    if (absl::Status s = ApplyModelConfig(source.config, options); !s.ok()) return s;
  }
  absl::StatusOr<PipelineEngines> engines =
      options.build_engines(options, EngineContext{metrics_.get(), clock_});
  if (!engines.ok()) return engines.status();
  if (engines->stereo == nullptr) {
    return absl::InvalidArgumentError("DepthServerOptions.build_engines: made no stereo engine");
  }
  const std::string& encoder = source.config.vfm_encoder();
  if (!encoder.empty() && (engines->vfm == nullptr || engines->vfm->Identity().encoder != encoder)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "vfm_encoder: ", encoder, " given, the weights hold ",
        engines->vfm ? engines->vfm->Identity().encoder : std::string("no VFM")));
  }
  ResolvePools(engines->stereo->Device(), options.pipeline);
  options.pipeline.clock = clock_;
  options.pipeline.memory_budget_bytes = memory_->capacity();
  options.pipeline.shared_memory = memory_->limited() ? memory_.get() : nullptr;
  auto pipeline = DepthPipeline::Create(options.pipeline, *std::move(engines), metrics_.get());
  if (!pipeline.ok()) return pipeline.status();
  if (options.max_memory_mb == kAutoMemoryBudget) LimitBudgetToDevice(**pipeline);
  LoadedModel loaded;
  loaded.info = BuildServerInfo(options, **pipeline, source);
  loaded.pipeline = *std::move(pipeline);
  loaded.limits = options.service.limits;
  return loaded;
}

void DepthServer::LimitBudgetToDevice(const DepthPipeline& pipeline) {
  std::optional<int64_t> left = pipeline.stereo_engine().DeviceMemoryForBatches();
  if (const MonoEngineFactory* vfm = pipeline.vfm_engine()) {
    const std::optional<int64_t> vfm_left = vfm->DeviceMemoryForBatches();
    if (vfm_left && (!left || *vfm_left < *left)) left = vfm_left;
  }
  if (!left) return;
  const int64_t before = memory_->capacity();
  memory_->LimitTo(std::max<int64_t>(1, int64_t(double(*left) * kAutoMemoryShare)));
  if (memory_->capacity() < before) {
    std::fprintf(stderr,
                 "depth_server: memory budget %lld MiB: %.0f%% of the %lld MiB the device has "
                 "left for batches once the model is loaded and warm\n",
                 static_cast<long long>(memory_->capacity() >> 20), kAutoMemoryShare * 100,
                 static_cast<long long>(*left >> 20));
  }
}

absl::Status DepthServer::StartModels(const DepthServerOptions& options) {
  auto fingerprints = std::make_shared<Fingerprinter>();
  ModelRepository::Options models;
  if (options.model_repository.empty()) {
    models.scan = [options, fingerprints] { return ScanFlagsModel(options, *fingerprints); };
  } else {
    models.scan = [root = options.model_repository, fingerprints] {
      return ScanModelDirectory(root, *fingerprints);
    };
  }
  models.load = [this, options](const ModelSource& source) { return LoadModel(options, source); };
  models.default_model = options.default_model;
  if (options.model_poll_s < 0) return absl::InvalidArgumentError("--model_poll_s must be >= 0");
  models.poll_interval = absl::Seconds(options.model_poll_s);
  models.memory_budget_bytes = memory_->capacity();
  models.clock = clock_;
  models.on_load = [metrics = metrics_.get()](const ModelLoadEvent& event) {
    metrics->RecordModelLoad(event.name, event.status.ok());
    if (event.status.ok()) {
      std::fprintf(stderr, "depth_server: model %s version %s loaded in %.1f s\n",
                   event.name.c_str(), event.version.c_str(),
                   absl::ToDoubleSeconds(event.load_time));
    } else {
      std::fprintf(stderr, "depth_server: model %s version %s failed to load: %s\n",
                   event.name.c_str(), event.version.empty() ? "?" : event.version.c_str(),
                   event.status.ToString().c_str());
    }
  };
  models.on_scan_error = [](const absl::Status& error) {
    std::fprintf(stderr, "depth_server: model scan failed, nothing changed: %s\n",
                 error.ToString().c_str());
  };
  absl::StatusOr<std::unique_ptr<ModelRepository>> repository =
      ModelRepository::Create(std::move(models));
  if (!repository.ok()) return repository.status();
  models_ = *std::move(repository);
  return absl::OkStatus();
}

absl::Status DepthServer::StartGrpc(DepthServerOptions& options) {
  absl::StatusOr<ServerSecurity> security = MakeServerSecurity(options.security);
  if (!security.ok()) return security.status();
  options.service.tenants = security->tenants;
  options.service.limits.max_response_bytes = options.max_message_bytes;
  // Remap tables of raw calibrated pairs, shared by every call.
  Rectifier::Options rectifier;
  rectifier.on_event = [metrics = metrics_.get()](CacheEvent e) {
    metrics->RecordRectificationCacheEvent(e);
  };
  options.service.limits.rectifier = std::make_shared<Rectifier>(std::move(rectifier));
  auto executor = ThreadPoolExecutor::Create(options.executor);
  if (!executor.ok()) return executor.status();
  executor_ = *std::move(executor);
  if (options.return_memory && options.return_memory_after_idle > absl::ZeroDuration()) {
    IdleWatch::Options idle;
    idle.idle = options.return_memory_after_idle;
    idle.on_idle = options.return_memory;
    idle.clock = clock_;
    absl::StatusOr<std::unique_ptr<IdleWatch>> watch = IdleWatch::Create(idle);
    if (!watch.ok()) return watch.status();
    idle_watch_ = *std::move(watch);
    options.service.activity = idle_watch_.get();
  }
  open_calls_ = std::make_unique<OpenCallLimit>(uint32_t(options.transport.max_open_calls));
  options.service.open_calls = open_calls_.get();
  service_ = std::make_unique<DepthServiceImpl>(options.service, metrics_.get(), executor_.get(),
                                                clock_);
  health_ = std::make_unique<HealthService>(kServiceName, open_calls_.get());
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  builder.AddListeningPort(absl::StrCat(options.host, ":", options.port), security->credentials,
                           &port_);
  builder.SetMaxReceiveMessageSize(int(options.max_message_bytes));
  builder.SetMaxSendMessageSize(int(options.max_message_bytes));
  ApplyTransportLimits(options.transport, builder);
  builder.RegisterService(service_.get());
  builder.RegisterService(health_.get());
  server_ = builder.BuildAndStart();
  if (!server_ || port_ == 0) {
    return absl::UnavailableError(
        absl::StrCat("cannot listen on ", options.host, ":", options.port));
  }
  return absl::OkStatus();
}

void DepthServer::Shutdown(absl::Duration drain_timeout, absl::Duration lame_duck) {
  if (shut_down_) return;
  shut_down_ = true;
  // gRPC's transport keeps wall time.
  const absl::Time deadline = absl::Now() + drain_timeout;
  health_->SetServing(false);
  service_->StartDraining();
  absl::SleepFor(std::min(lame_duck, drain_timeout));
  // Watch streams would hold the transport's shutdown until the deadline.
  health_->Shutdown();
  server_->Shutdown(absl::ToChronoTime(deadline));
  metrics_->WatchMemory(nullptr);
  // Waits for the versions' last calls, then stops their pipelines.
  models_.reset();
  // Scrapes are served while draining; one being answered gets what is left.
  metrics_->StopExposer(deadline);
}

DepthServer::~DepthServer() {
  if (server_) Shutdown(absl::Seconds(5));
}

}  // namespace depth::server
