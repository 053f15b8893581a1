// Every Prometheus metric family of the server, built in one place, plus the
// HTTP exposer serving them on /metrics. Thread-safe; counters and histograms
// are created on first use of a label set.
#ifndef DEPTH_SERVER_SERVICE_SERVER_METRICS_H_
#define DEPTH_SERVER_SERVICE_SERVER_METRICS_H_

#include <memory>
#include <string>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "depth/v1/depth_service.pb.h"
#include "server/engine_api/engine.h"
#include "server/base/lru_cache.h"
#include "server/scheduling/depth_pipeline.h"
#include "server/scheduling/flow.h"
#include "server/scheduling/memory_budget.h"
#include "server/scheduling/worker_pool.h"
#include "server/service/metrics_http_server.h"

namespace prometheus {
class Registry;
template <typename T>
class Family;
class Counter;
class Gauge;
class Histogram;
}  // namespace prometheus

namespace depth::server {

// A finished request's labels, each bounded by the API or the configuration.
struct RequestLabels {
  // callers.h's PriorityLabel of the class it asked for.
  std::string priority = "normal";
  // Caller::metrics_tenant; empty: not counted per tenant.
  std::string tenant;
  // The repository model that answered (bounded by the repository); empty
  // when the request failed before one was known.
  std::string model;
};

class ServerMetrics final : public PoolObserver {
 public:
  ServerMetrics();
  ~ServerMetrics() override;

  // Serves /metrics on host:port (port 0 picks one). Returns the bound port.
  absl::StatusOr<int> StartExposer(const std::string& host, int port,
                                   const MetricsHttpServer::Options& options = {});
  // Stops serving /metrics: responses being written get until `deadline`.
  // Blocks until then at most; no-op without an exposer.
  void StopExposer(absl::Time deadline);

  void RecordRequest(const std::string& rpc, absl::StatusCode code, double seconds,
                     const RequestLabels& labels = {});
  void RecordStage(const std::string& stage, double seconds);
  void RecordCacheEvent(const std::string& engine, CacheEvent event);
  // The shared rectification tables' cache (server/codec/rectifier.h).
  void RecordRectificationCacheEvent(CacheEvent event);
  void RecordStreamFramesDropped(uint64_t frames);
  // Refinement iterations a request ran, and whether its budget cut them.
  void RecordIterations(int iterations, bool budget_cut);
  // Stage latencies and iterations of one answered stereo request.
  void RecordStereoCall(const depth::v1::Timings& timings, const StereoJobResult& result);
  void StreamOpened();
  void StreamClosed();
  // A unary call accepted by the service / answered.
  void UnaryStarted(const std::string& rpc);
  void UnaryFinished(const std::string& rpc);
  // One finished load of a repository model.
  void RecordModelLoad(const std::string& model, bool ok);
  // A gauge set to 1 labelled with a loaded model's identity.
  void SetModelInfo(const std::string& role, const EngineIdentity& identity);

  // PoolObserver.
  void OnBatch(const std::string& pool, size_t batch_size) override;
  void OnQueueDepth(const std::string& pool, size_t depth) override;
  void OnDropped(const std::string& pool, absl::StatusCode code) override;
  void OnQueueWait(const std::string& pool, Priority priority, absl::Duration wait) override;

  // Reports `budget`'s capacity, bytes reserved (now and at most) and
  // waiting reservations, read at each scrape; null stops it. The budget must
  // stay alive until WatchMemory(nullptr) returns.
  void WatchMemory(const MemoryBudget* budget);

  // The text exposition of every family (tests, debugging).
  std::string Serialize() const;

 private:
  std::shared_ptr<prometheus::Registry> registry_;
  std::unique_ptr<MetricsHttpServer> exposer_;
  prometheus::Family<prometheus::Counter>* requests_;
  prometheus::Family<prometheus::Counter>* tenant_requests_;
  prometheus::Family<prometheus::Histogram>* queue_wait_;
  prometheus::Family<prometheus::Histogram>* request_latency_;
  prometheus::Family<prometheus::Histogram>* stage_latency_;
  prometheus::Family<prometheus::Histogram>* batch_size_;
  prometheus::Family<prometheus::Gauge>* queue_depth_;
  prometheus::Family<prometheus::Counter>* dropped_;
  prometheus::Family<prometheus::Counter>* cache_events_;
  prometheus::Family<prometheus::Counter>* rectification_cache_events_;
  prometheus::Family<prometheus::Gauge>* model_info_;
  prometheus::Family<prometheus::Counter>* model_loads_;
  prometheus::Histogram* iterations_run_;
  prometheus::Counter* budget_cut_;
  prometheus::Gauge* inflight_streams_;
  prometheus::Family<prometheus::Gauge>* inflight_requests_;
  prometheus::Counter* stream_frames_dropped_;
  prometheus::Family<prometheus::Gauge>* memory_;
  prometheus::Gauge* memory_waiting_;
  mutable absl::Mutex memory_mu_;
  const MemoryBudget* watched_memory_ ABSL_GUARDED_BY(memory_mu_) = nullptr;
};

}  // namespace depth::server

#endif  // DEPTH_SERVER_SERVICE_SERVER_METRICS_H_
