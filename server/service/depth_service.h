// The gRPC edge: DepthService over gRPC's callback API. Reactions only move
// messages: each unary call hands its request to the executor (UNAVAILABLE
// when the executor's queue is full), which runs it through calls.h and
// finishes from its completion; each StreamStereo call is one reactor
// forwarding its events to a StreamSession (stream_session.h), which holds
// the stream's logic. absl::Status from inside becomes grpc::Status here and
// nowhere else.
//
// Each call's caller (callers.h) is its token's tenant, else its
// depth-client-id metadata, else its peer's address: the caller's unary calls
// share one fair-share flow, each stream has its own.
//
// Each request is answered by the model it names (ForModel in calls.h):
// unary calls pin the version serving at their start until they finish; a
// stream resolves its model at every frame.
//
// Until SetReady is called (models loaded and warm) and after StartDraining,
// new calls are answered UNAVAILABLE; StartDraining also drains every open
// stream (StreamSession::Drain), ending it UNAVAILABLE once the frames it
// has read are answered, so that its client resumes on another replica.
#ifndef DEPTH_SERVER_SERVICE_DEPTH_SERVICE_H_
#define DEPTH_SERVER_SERVICE_DEPTH_SERVICE_H_

#include <atomic>
#include <functional>
#include <memory>
#include <thread>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_set.h"
#include "absl/status/status.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "depth/v1/depth_service.grpc.pb.h"
#include "server/base/clock.h"
#include "server/codec/stereo_request.h"
#include "server/scheduling/depth_pipeline.h"
#include "server/scheduling/executor.h"
#include "server/service/calls.h"
#include "server/service/inflight_limiter.h"
#include "server/service/open_call_limit.h"
#include "server/service/server_metrics.h"
#include "server/service/service_observer.h"
#include "server/service/tenants.h"

namespace depth::server {

class StreamSession;

struct ServiceOptions {
  RequestLimits limits;
  // Frames of one stream read but not yet answered; the server stops reading
  // the stream while this many are outstanding.
  uint32_t stream_window = 4;
  // Unary calls and stream frames one caller (callers.h) may have in flight;
  // beyond it RESOURCE_EXHAUSTED. 0 = no limit.
  uint32_t max_inflight_per_client = 0;
  // The token file's tenants (server_credentials.h); null without tokens.
  std::shared_ptr<const TenantTable> tenants;
  // Told of cancellations and dropped frames; null = none. Must outlive the
  // service.
  ServiceObserver* observer = nullptr;
  // Told of every unary call and stream frame in flight (the server's work);
  // null = none. Must outlive the service.
  IdleWatch* activity = nullptr;
  // A stream whose client has sent nothing (and waits for no answer) this
  // long is ended with DEADLINE_EXCEEDED, so that idle streams do not hold
  // their memory and slots for good. 0 = never.
  absl::Duration stream_idle_timeout = absl::Seconds(300);
  // Every call and stream holds one of its slots while open (RESOURCE_EXHAUSTED
  // beyond it); null = no cap. Must outlive the service.
  OpenCallLimit* open_calls = nullptr;
};

grpc::Status ToGrpcStatus(const absl::Status& status);

class DepthServiceImpl final : public depth::v1::DepthService::CallbackService {
 public:
  // `metrics`, `executor` (which decodes requests and completes responses)
  // and `clock` (the server's) must outlive the service.
  DepthServiceImpl(const ServiceOptions& options, ServerMetrics* metrics, Executor* executor,
                   const Clock* clock);
  ~DepthServiceImpl() override;

  // Starts serving the models of `models`, which must outlive every call
  // (the server destroys it once the gRPC server has shut down).
  void SetReady(const ModelRepository* models);
  // New calls are refused from now on; accepted unary calls still complete,
  // open streams answer the frames they have read, then end UNAVAILABLE.
  void StartDraining();

  grpc::ServerUnaryReactor* EstimateStereo(grpc::CallbackServerContext* context,
                                           const depth::v1::StereoRequest* request,
                                           depth::v1::StereoResponse* response) override;
  grpc::ServerUnaryReactor* EstimateMono(grpc::CallbackServerContext* context,
                                         const depth::v1::MonoRequest* request,
                                         depth::v1::MonoResponse* response) override;
  grpc::ServerBidiReactor<depth::v1::StereoRequest, depth::v1::StereoResponse>* StreamStereo(
      grpc::CallbackServerContext* context) override;
  grpc::ServerUnaryReactor* GetServerInfo(grpc::CallbackServerContext* context,
                                          const depth::v1::ServerInfoRequest* request,
                                          depth::v1::ServerInfo* response) override;

 private:
  class StreamReactor;
  class UnaryReactor;

  // OK when calls are accepted now.
  absl::Status CheckAccepting() const;
  // The open streams' sessions, which StartDraining drains; a session is
  // tracked from before its Start until its reactor's OnDone.
  void TrackStream(StreamSession* session);
  void UntrackStream(StreamSession* session);
  // A unary call as accepted: `accepted` is OK when it may go on to the
  // executor; `finish` (call it once, also when not accepted) ends it with a
  // status, recording it in the metrics and releasing its in-flight slot.
  struct UnaryCall {
    grpc::ServerUnaryReactor* reactor = nullptr;  // deletes itself when done
    CallStart call;
    // With the model the request named, pinned.
    CallEnvironment env;
    std::function<void(const absl::Status&)> finish;
    absl::Status accepted;
  };
  UnaryCall AcceptUnary(const char* rpc, grpc::CallbackServerContext* context,
                        int requested_priority, const std::string& model);
  // What a call of `context` arriving now knows of itself (its flow is the
  // caller's), or the error identifying its caller.
  absl::StatusOr<CallStart> StartOf(grpc::CallbackServerContext* context) const;
  // The idle-stream limit's thread: ends streams idle for
  // options_.stream_idle_timeout, checking a few times per timeout.
  void EndIdleStreams();
  void StopEndingIdleStreams();

  const ServiceOptions options_;
  ServerMetrics* const metrics_;
  Executor* const executor_;
  const Clock& clock_;
  // Set by SetReady, read-only after it.
  CallEnvironment env_;
  InflightLimiter limiter_;
  std::atomic<uint64_t> streams_started_{0};
  std::atomic<bool> ready_{false};
  std::atomic<bool> draining_{false};
  // Streams open now (each session registered by its reactor until OnDone),
  // for the drain and the idle-stream limit.
  absl::Mutex streams_mu_;
  absl::CondVar streams_changed_;
  absl::flat_hash_set<StreamSession*> streams_ ABSL_GUARDED_BY(streams_mu_);
  bool streams_draining_ ABSL_GUARDED_BY(streams_mu_) = false;
  bool stop_ending_idle_ ABSL_GUARDED_BY(streams_mu_) = false;
  std::thread idle_streams_;
};

}  // namespace depth::server

#endif  // DEPTH_SERVER_SERVICE_DEPTH_SERVICE_H_
