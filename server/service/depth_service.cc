#include "server/service/depth_service.h"

#include <algorithm>
#include <chrono>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "server/service/server_credentials.h"
#include "server/service/stream_session.h"

namespace depth::server {
namespace {

using depth::v1::StereoRequest;
using depth::v1::StereoResponse;

// The call's deadline on the server's clock: gRPC's is wall time, so what is
// left of it is carried over (the same instant with the real clock).
absl::Time TransportDeadline(const grpc::CallbackServerContext* context, const Clock& clock) {
  const auto deadline = context->deadline();
  if (deadline == std::chrono::system_clock::time_point::max()) return absl::InfiniteFuture();
  return clock.Now() + (absl::FromChrono(deadline) - absl::Now());
}

}  // namespace

grpc::Status ToGrpcStatus(const absl::Status& status) {
  return grpc::Status(static_cast<grpc::StatusCode>(status.code()), std::string(status.message()));
}

DepthServiceImpl::DepthServiceImpl(const ServiceOptions& options, ServerMetrics* metrics,
                                   Executor* executor, const Clock* clock)
    : options_(options),
      metrics_(metrics),
      executor_(executor),
      clock_(clock ? *clock : RealClock::Get()),
      limiter_(options.max_inflight_per_client, options.activity) {
  if (options_.stream_idle_timeout > absl::ZeroDuration()) {
    idle_streams_ = std::thread([this] { EndIdleStreams(); });
  }
}

DepthServiceImpl::~DepthServiceImpl() {
  StartDraining();
  StopEndingIdleStreams();
}

void DepthServiceImpl::StopEndingIdleStreams() {
  {
    absl::MutexLock lock(&streams_mu_);
    stop_ending_idle_ = true;
    streams_changed_.SignalAll();
  }
  if (idle_streams_.joinable()) idle_streams_.join();
}

void DepthServiceImpl::SetReady(const ModelRepository* models) {
  env_ = CallEnvironment{nullptr, executor_, metrics_, nullptr, &options_.limits, &clock_};
  env_.models = models;
  ready_.store(true, std::memory_order_release);
}

void DepthServiceImpl::StartDraining() {
  draining_.store(true);
  absl::MutexLock lock(&streams_mu_);
  streams_draining_ = true;
  // A session's Finish never runs its reactor's OnDone inline, so none of
  // them leaves the set while this holds the lock.
  for (StreamSession* session : streams_) session->Drain();
}

void DepthServiceImpl::TrackStream(StreamSession* session) {
  absl::MutexLock lock(&streams_mu_);
  streams_.insert(session);
  if (streams_draining_) session->Drain();
}

void DepthServiceImpl::UntrackStream(StreamSession* session) {
  absl::MutexLock lock(&streams_mu_);
  streams_.erase(session);
}

// A unary call's reactor: it learns of the client's cancellation (the
// pipeline then never computes the call) and tells the observer.
class DepthServiceImpl::UnaryReactor final : public grpc::ServerUnaryReactor {
 public:
  UnaryReactor(const char* rpc, ServiceObserver* observer) : rpc_(rpc), observer_(observer) {}
  bool cancelled() const { return cancelled_.load(std::memory_order_acquire); }

  void OnCancel() override {
    cancelled_.store(true, std::memory_order_release);
    if (observer_ != nullptr) observer_->OnUnaryCancelled(rpc_);
  }
  void OnDone() override { delete this; }

 private:
  const char* const rpc_;
  ServiceObserver* const observer_;
  std::atomic<bool> cancelled_{false};
};

DepthServiceImpl::UnaryCall DepthServiceImpl::AcceptUnary(const char* rpc,
                                                           grpc::CallbackServerContext* context,
                                                           int requested_priority,
                                                           const std::string& model) {
  UnaryCall unary;
  auto* reactor = new UnaryReactor(rpc, options_.observer);
  unary.reactor = reactor;
  absl::StatusOr<CallStart> call = StartOf(context);
  unary.accepted = CheckAccepting();
  if (unary.accepted.ok()) unary.accepted = call.status();
  if (call.ok()) {
    unary.call = *std::move(call);
    // The reactor outlives everything that polls it: Finish comes after.
    unary.call.is_cancelled = [reactor, context] {
      return reactor->cancelled() || context->IsCancelled();
    };
  } else {
    unary.call.start = clock_.Now();
  }
  RequestLabels labels{std::string(PriorityLabel(requested_priority))};
  auto slot = std::make_shared<InflightLimiter::Slot>();
  auto open_slot = std::make_shared<OpenCallLimit::Slot>();
  if (unary.accepted.ok() && options_.open_calls != nullptr) {
    absl::StatusOr<OpenCallLimit::Slot> opened = options_.open_calls->Open();
    if (opened.ok()) {
      *open_slot = *std::move(opened);
    } else {
      unary.accepted = opened.status();
    }
  }
  if (unary.accepted.ok()) {
    absl::StatusOr<CallEnvironment> env = ForModel(env_, model);
    if (env.ok()) {
      unary.env = *std::move(env);
      labels.model = ModelLabel(unary.env);
    } else {
      unary.accepted = env.status();
    }
  }
  if (unary.accepted.ok()) {
    labels.tenant = unary.call.caller.metrics_tenant;
    absl::StatusOr<InflightLimiter::Slot> acquired = limiter_.Acquire(unary.call.caller.id);
    if (acquired.ok()) {
      *slot = *std::move(acquired);
    } else {
      unary.accepted = acquired.status();
    }
  }
  metrics_->UnaryStarted(rpc);
  unary.finish = [metrics = metrics_, &clock = clock_, rpc, reactor = unary.reactor,
                  start = unary.call.start,
                  labels = std::move(labels), slot, open_slot](const absl::Status& status) {
    slot->Release();
    open_slot->Release();
    metrics->RecordRequest(rpc, status.code(), MillisSince(clock, start) / 1e3, labels);
    metrics->UnaryFinished(rpc);
    reactor->Finish(ToGrpcStatus(status));
  };
  return unary;
}

absl::StatusOr<CallStart> DepthServiceImpl::StartOf(grpc::CallbackServerContext* context) const {
  const Tenant* tenant = nullptr;
  if (options_.tenants != nullptr) {
    // The token processor has checked the token and named its tenant.
    for (const grpc::string_ref& name : context->auth_context()->FindPropertyValues(kTenantProperty)) {
      tenant = options_.tenants->FindByName(absl::string_view(name.data(), name.size()));
    }
    if (tenant == nullptr) return absl::UnauthenticatedError("the call carries no known tenant");
  }
  absl::string_view client_id;
  const auto& metadata = context->client_metadata();
  if (auto it = metadata.find(kClientIdMetadata); it != metadata.end()) {
    client_id = absl::string_view(it->second.data(), it->second.size());
  }
  absl::StatusOr<Caller> caller = IdentifyCaller(tenant, client_id, context->peer());
  if (!caller.ok()) return caller.status();
  CallStart call{clock_.Now(), TransportDeadline(context, clock_),
                 [context] { return context->IsCancelled(); }, *std::move(caller)};
  call.flow_id = call.caller.id;
  return call;
}

absl::Status DepthServiceImpl::CheckAccepting() const {
  if (draining_.load()) return absl::UnavailableError("server is shutting down");
  if (!ready_.load(std::memory_order_acquire)) {
    return absl::UnavailableError("server is loading its models; retry shortly");
  }
  return absl::OkStatus();
}

grpc::ServerUnaryReactor* DepthServiceImpl::EstimateStereo(grpc::CallbackServerContext* context,
                                                           const StereoRequest* request,
                                                           StereoResponse* response) {
  UnaryCall unary =
      AcceptUnary("EstimateStereo", context, request->options().priority(), request->model());
  if (unary.accepted.ok()) {
    const Flow flow = ExecutorFlow(unary.call, request->options().priority());
    unary.accepted = executor_->TrySchedule([env = unary.env, call = unary.call, request, response,
                                             finish = unary.finish] {
      absl::StatusOr<DecodedStereo> decoded =
          DecodeStereo(env, *request, request->options(), call);
      if (!decoded.ok()) {
        finish(decoded.status());
        return;
      }
      response->set_tag(request->tag());
      absl::Status submitted = SubmitStereo(
          env, *std::move(decoded), response,
          [finish](absl::Status status, ComputedState) { finish(status); });
      if (!submitted.ok()) finish(submitted);
    }, flow);
  }
  if (!unary.accepted.ok()) unary.finish(unary.accepted);
  return unary.reactor;
}

grpc::ServerUnaryReactor* DepthServiceImpl::EstimateMono(grpc::CallbackServerContext* context,
                                                         const depth::v1::MonoRequest* request,
                                                         depth::v1::MonoResponse* response) {
  UnaryCall unary = AcceptUnary("EstimateMono", context, request->priority(), request->model());
  if (unary.accepted.ok()) {
    const Flow flow = ExecutorFlow(unary.call, request->priority());
    unary.accepted = executor_->TrySchedule([env = unary.env, call = unary.call, request, response,
                                             finish = unary.finish] {
      absl::StatusOr<DecodedMono> decoded = DecodeMono(env, *request, call);
      if (!decoded.ok()) {
        finish(decoded.status());
        return;
      }
      response->set_tag(request->tag());
      absl::Status submitted = SubmitMono(env, *std::move(decoded), *request, response, finish);
      if (!submitted.ok()) finish(submitted);
    }, flow);
  }
  if (!unary.accepted.ok()) unary.finish(unary.accepted);
  return unary.reactor;
}

grpc::ServerUnaryReactor* DepthServiceImpl::GetServerInfo(grpc::CallbackServerContext* context,
                                                          const depth::v1::ServerInfoRequest*,
                                                          depth::v1::ServerInfo* response) {
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  absl::Status status = CheckAccepting();
  absl::StatusOr<CallEnvironment> default_model;
  if (status.ok()) {
    default_model = ForModel(env_, "");
    // The default model may be unloading (removed from the repository):
    // the list still answers.
    if (default_model.ok()) *response = *default_model->info;
    for (depth::v1::ModelStatus& model : env_.models->Statuses()) {
      *response->add_models() = std::move(model);
    }
    response->set_default_model(env_.models->default_model());
  }
  metrics_->RecordRequest("GetServerInfo", status.code(), 0);
  reactor->Finish(ToGrpcStatus(status));
  return reactor;
}

// One StreamStereo call: forwards gRPC's events to its StreamSession and the
// session's reads, writes and finish to gRPC. Deletes itself in OnDone, which
// gRPC calls only after Finish, itself called by the session only once
// nothing of the stream is left in the executor or the pipeline.
class DepthServiceImpl::StreamReactor final
    : public grpc::ServerBidiReactor<StereoRequest, StereoResponse> {
 public:
  // `accepting` is read before the session's environment: SetReady publishes
  // the pipeline before the flag. An error in `call` fails the stream.
  StreamReactor(DepthServiceImpl* service, const absl::Status& accepting,
                absl::StatusOr<CallStart> call, OpenCallLimit::Slot open_slot)
      : service_(service),
        open_slot_(std::move(open_slot)),
        sink_(this),
        session_(Environment(*service), &sink_, call.ok() ? *std::move(call) : CallStart{}) {
    service_->metrics_->StreamOpened();
    service_->TrackStream(&session_);
    session_.Start(accepting.ok() ? call.status() : accepting);
  }

  void OnReadDone(bool ok) override { session_.OnReadDone(ok); }
  void OnWriteDone(bool ok) override { session_.OnWriteDone(ok); }
  void OnCancel() override { session_.OnCancel(); }
  void OnDone() override {
    service_->UntrackStream(&session_);
    service_->metrics_->StreamClosed();
    delete this;
  }

 private:
  static StreamEnvironment Environment(DepthServiceImpl& service) {
    return StreamEnvironment{service.env_, service.options_.stream_window, &service.limiter_,
                             service.options_.observer};
  }

  // The session's reads, writes and finish, passed on to the call. A member,
  // not a second base: GCC emits a second base's this-adjusting thunks without
  // line information, so gRPC's inline StartWrite showed in ThreadSanitizer's
  // stacks as our code and tests/hardening/tsan_triage.py blamed us for its
  // hand-offs.
  class Sink final : public StreamSink {
   public:
    explicit Sink(StreamReactor* reactor) : reactor_(reactor) {}
    void StartRead(StereoRequest* request) override { reactor_->StartRead(request); }
    void StartWrite(const StereoResponse* response) override { reactor_->StartWrite(response); }
    void Finish(const absl::Status& status) override { reactor_->Finish(ToGrpcStatus(status)); }

   private:
    StreamReactor* const reactor_;
  };

  DepthServiceImpl* const service_;
  // Held until the stream is done (the server-wide cap).
  OpenCallLimit::Slot open_slot_;
  Sink sink_;
  StreamSession session_;
};

void DepthServiceImpl::EndIdleStreams() {
  const absl::Duration timeout = options_.stream_idle_timeout;
  const absl::Status idle = absl::DeadlineExceededError(absl::StrCat(
      "the stream sent nothing for ", absl::FormatDuration(timeout),
      " (--stream_idle_timeout_s); open a new one to go on"));
  const absl::Duration period = std::min(absl::Seconds(1), timeout / 4);
  absl::MutexLock lock(&streams_mu_);
  while (!stop_ending_idle_) {
    const absl::Time next = clock_.Now() + period;
    while (!stop_ending_idle_ && clock_.Now() < next) {
      clock_.WaitUntil(streams_changed_, streams_mu_, next);
    }
    if (stop_ending_idle_) break;
    const absl::Time since = clock_.Now() - timeout;
    // A stream's Finish never calls back into OnDone inline.
    for (StreamSession* session : streams_) session->EndIfIdleSince(since, idle);
  }
}

grpc::ServerBidiReactor<StereoRequest, StereoResponse>* DepthServiceImpl::StreamStereo(
    grpc::CallbackServerContext* context) {
  absl::Status accepting = CheckAccepting();
  OpenCallLimit::Slot open_slot;
  if (accepting.ok() && options_.open_calls != nullptr) {
    absl::StatusOr<OpenCallLimit::Slot> opened = options_.open_calls->Open();
    if (opened.ok()) {
      open_slot = *std::move(opened);
    } else {
      accepting = opened.status();
    }
  }
  absl::StatusOr<CallStart> call = StartOf(context);
  // Each stream is a flow of its own.
  if (call.ok()) absl::StrAppend(&call->flow_id, "/stream-", streams_started_.fetch_add(1));
  return new StreamReactor(this, accepting, std::move(call), std::move(open_slot));
}

}  // namespace depth::server
