#include "server/service/server_metrics.h"

#include <algorithm>

#include <prometheus/counter.h>
#include <prometheus/gauge.h>
#include <prometheus/histogram.h>
#include <prometheus/registry.h>
#include <prometheus/text_serializer.h>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

namespace depth::server {
namespace {

// Seconds, from 1 ms to 2 min: CPU stereo at full resolution takes seconds.
const prometheus::Histogram::BucketBoundaries& LatencyBuckets() {
  static const auto* buckets = new prometheus::Histogram::BucketBoundaries{
      0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 30, 60, 120};
  return *buckets;
}

const prometheus::Histogram::BucketBoundaries& BatchBuckets() {
  static const auto* buckets =
      new prometheus::Histogram::BucketBoundaries{1, 2, 3, 4, 6, 8, 12, 16, 24, 32};
  return *buckets;
}

std::string CodeName(absl::StatusCode code) { return absl::StatusCodeToString(code); }

const char* CacheEventName(CacheEvent event) {
  return event == CacheEvent::kHit ? "hit" : event == CacheEvent::kMiss ? "miss" : "eviction";
}

}  // namespace

ServerMetrics::ServerMetrics() : registry_(std::make_shared<prometheus::Registry>()) {
  requests_ = &prometheus::BuildCounter()
                   .Name("depth_requests_total")
                   .Help("Finished RPCs (streams count each frame) by method, status code, "
                         "the priority asked for and the model that answered (\"\" when the "
                         "request failed before one was known)")
                   .Register(*registry_);
  tenant_requests_ = &prometheus::BuildCounter()
                          .Name("depth_tenant_requests_total")
                          .Help("Finished RPCs (streams count each frame) by tenant of the token "
                                "file (\"other\" for tenants it does not name) and status code")
                          .Register(*registry_);
  queue_wait_ = &prometheus::BuildHistogram()
                     .Name("depth_queue_wait_seconds")
                     .Help("Time a request waited in a pool's queue, by pool and priority class")
                     .Register(*registry_);
  request_latency_ = &prometheus::BuildHistogram()
                          .Name("depth_request_latency_seconds")
                          .Help("End-to-end latency of an RPC (per frame for streams), by method "
                                "and model")
                          .Register(*registry_);
  model_loads_ = &prometheus::BuildCounter()
                      .Name("depth_model_loads_total")
                      .Help("Model repository loads by model and result (ok, failed)")
                      .Register(*registry_);
  stage_latency_ = &prometheus::BuildHistogram()
                        .Name("depth_stage_latency_seconds")
                        .Help("Time spent per request in each stage (decode, queue, vfm, stereo, encode)")
                        .Register(*registry_);
  batch_size_ = &prometheus::BuildHistogram()
                     .Name("depth_batch_size")
                     .Help("Requests per computed batch, by pool")
                     .Register(*registry_);
  queue_depth_ = &prometheus::BuildGauge()
                      .Name("depth_queue_depth")
                      .Help("Requests waiting in a pool's queue")
                      .Register(*registry_);
  dropped_ = &prometheus::BuildCounter()
                  .Name("depth_queue_dropped_total")
                  .Help("Requests dropped before compute (expired or cancelled while queued)")
                  .Register(*registry_);
  cache_events_ = &prometheus::BuildCounter()
                       .Name("depth_resolution_cache_events_total")
                       .Help("Per-resolution cache hits, misses and evictions by engine")
                       .Register(*registry_);
  rectification_cache_events_ =
      &prometheus::BuildCounter()
           .Name("depth_rectification_cache_events_total")
           .Help("Rectification remap tables per (calibration, size): hits, misses, evictions")
           .Register(*registry_);
  model_info_ = &prometheus::BuildGauge()
                     .Name("depth_model_info")
                     .Help("Loaded models (value 1), labelled with their identity")
                     .Register(*registry_);
  iterations_run_ = &prometheus::BuildHistogram()
                         .Name("depth_iterations_run")
                         .Help("Refinement iterations run per request (neural engine)")
                         .Register(*registry_)
                         .Add({}, prometheus::Histogram::BucketBoundaries{
                                      1, 2, 4, 6, 8, 12, 16, 20, 24, 28, 32, 48, 64});
  budget_cut_ = &prometheus::BuildCounter()
                     .Name("depth_budget_cut_requests_total")
                     .Help("Requests whose latency budget cut their iterations")
                     .Register(*registry_)
                     .Add({});
  inflight_streams_ = &prometheus::BuildGauge()
                           .Name("depth_inflight_streams")
                           .Help("Open StreamStereo calls")
                           .Register(*registry_)
                           .Add({});
  inflight_requests_ = &prometheus::BuildGauge()
                            .Name("depth_inflight_requests")
                            .Help("Unary calls accepted and not yet answered")
                            .Register(*registry_);
  stream_frames_dropped_ = &prometheus::BuildCounter()
                                .Name("depth_stream_frames_dropped_total")
                                .Help("Stream frames answered as dropped by the LATEST policy")
                                .Register(*registry_)
                                .Add({});
  memory_ = &prometheus::BuildGauge()
                 .Name("depth_memory_bytes")
                 .Help("The compute memory budget (state=budget, 0 = none) and the estimated "
                       "bytes its batches reserve (state=reserved now, state=peak at most)")
                 .Register(*registry_);
  memory_waiting_ = &prometheus::BuildGauge()
                         .Name("depth_memory_waiting_batches")
                         .Help("Batches waiting for room in the compute memory budget")
                         .Register(*registry_)
                         .Add({});
}

void ServerMetrics::WatchMemory(const MemoryBudget* budget) {
  absl::MutexLock lock(&memory_mu_);
  watched_memory_ = budget;
}

ServerMetrics::~ServerMetrics() = default;

absl::StatusOr<int> ServerMetrics::StartExposer(const std::string& host, int port,
                                                const MetricsHttpServer::Options& options) {
  absl::StatusOr<std::unique_ptr<MetricsHttpServer>> server =
      MetricsHttpServer::Start(host, port, [this] { return Serialize(); }, options);
  if (!server.ok()) return server.status();
  exposer_ = std::move(*server);
  return exposer_->port();
}

void ServerMetrics::StopExposer(absl::Time deadline) {
  if (exposer_) exposer_->Stop(deadline);
}

void ServerMetrics::RecordRequest(const std::string& rpc, absl::StatusCode code, double seconds,
                                  const RequestLabels& labels) {
  requests_
      ->Add({{"rpc", rpc},
             {"code", CodeName(code)},
             {"priority", labels.priority},
             {"model", labels.model}})
      .Increment();
  if (!labels.tenant.empty()) {
    tenant_requests_->Add({{"tenant", labels.tenant}, {"code", CodeName(code)}}).Increment();
  }
  request_latency_->Add({{"rpc", rpc}, {"model", labels.model}}, LatencyBuckets())
      .Observe(seconds);
}

void ServerMetrics::RecordStage(const std::string& stage, double seconds) {
  stage_latency_->Add({{"stage", stage}}, LatencyBuckets()).Observe(seconds);
}

void ServerMetrics::RecordCacheEvent(const std::string& engine, CacheEvent event) {
  cache_events_->Add({{"engine", engine}, {"event", CacheEventName(event)}}).Increment();
}

void ServerMetrics::RecordRectificationCacheEvent(CacheEvent event) {
  rectification_cache_events_->Add({{"event", CacheEventName(event)}}).Increment();
}

void ServerMetrics::RecordStreamFramesDropped(uint64_t frames) {
  stream_frames_dropped_->Increment(double(frames));
}

void ServerMetrics::RecordIterations(int iterations, bool budget_cut) {
  iterations_run_->Observe(double(iterations));
  if (budget_cut) budget_cut_->Increment();
}

void ServerMetrics::StreamOpened() { inflight_streams_->Increment(); }
void ServerMetrics::StreamClosed() { inflight_streams_->Decrement(); }
void ServerMetrics::UnaryStarted(const std::string& rpc) {
  inflight_requests_->Add({{"rpc", rpc}}).Increment();
}
void ServerMetrics::UnaryFinished(const std::string& rpc) {
  inflight_requests_->Add({{"rpc", rpc}}).Decrement();
}

void ServerMetrics::RecordModelLoad(const std::string& model, bool ok) {
  model_loads_->Add({{"model", model}, {"result", ok ? "ok" : "failed"}}).Increment();
}

void ServerMetrics::SetModelInfo(const std::string& role, const EngineIdentity& identity) {
  model_info_
      ->Add({{"role", role},
             {"engine", identity.engine},
             {"model", identity.model},
             {"device", identity.device},
             {"dtype", identity.dtype}})
      .Set(1);
}

void ServerMetrics::RecordStereoCall(const depth::v1::Timings& t, const StereoJobResult& result) {
  RecordStage("decode", t.decode_ms() / 1e3);
  RecordStage("queue", t.queue_ms() / 1e3);
  if (result.vfm_ms > 0) RecordStage("vfm", t.vfm_ms() / 1e3);
  RecordStage("stereo", t.stereo_ms() / 1e3);
  RecordStage("encode", t.encode_ms() / 1e3);
  if (result.output.iterations_run > 0) {
    RecordIterations(result.output.iterations_run, result.output.budget_cut);
  }
}

void ServerMetrics::OnBatch(const std::string& pool, size_t batch_size) {
  batch_size_->Add({{"pool", pool}}, BatchBuckets()).Observe(double(batch_size));
}

void ServerMetrics::OnQueueDepth(const std::string& pool, size_t depth) {
  queue_depth_->Add({{"pool", pool}}).Set(double(depth));
}

void ServerMetrics::OnQueueWait(const std::string& pool, Priority priority, absl::Duration wait) {
  queue_wait_->Add({{"pool", pool}, {"priority", std::string(PriorityName(priority))}},
                   LatencyBuckets())
      .Observe(absl::ToDoubleSeconds(wait));
}

void ServerMetrics::OnDropped(const std::string& pool, absl::StatusCode code) {
  dropped_->Add({{"pool", pool}, {"code", CodeName(code)}}).Increment();
}

std::string ServerMetrics::Serialize() const {
  {
    absl::MutexLock lock(&memory_mu_);
    if (watched_memory_) {
      const MemoryBudget& budget = *watched_memory_;
      memory_->Add({{"state", "budget"}}).Set(double(std::max<int64_t>(0, budget.capacity())));
      memory_->Add({{"state", "reserved"}}).Set(double(budget.in_use()));
      memory_->Add({{"state", "peak"}}).Set(double(budget.peak_in_use()));
      memory_waiting_->Set(double(budget.waiting()));
    }
  }
  return prometheus::TextSerializer().Serialize(registry_->Collect());
}

}  // namespace depth::server
