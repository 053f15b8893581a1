#include "server/service/depth_service.h"

#include <algorithm>
#include <chrono>
#include <utility>

#include "absl/time/clock.h"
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
      clock_(clock ? *clock : RealClock::Get()) {}

DepthServiceImpl::~DepthServiceImpl() { Stop(); }

void DepthServiceImpl::SetReady(std::unique_ptr<DepthPipeline> pipeline,
                                depth::v1::ServerInfo info) {
  pipeline_ = std::move(pipeline);
  info_ = std::move(info);
  env_ = CallEnvironment{pipeline_.get(), executor_, metrics_, &info_, &options_.limits, &clock_};
  ready_.store(true, std::memory_order_release);
}

void DepthServiceImpl::StartDraining() { draining_.store(true); }

void DepthServiceImpl::Stop() {
  StartDraining();
  if (pipeline_) pipeline_->Shutdown();
}

std::function<void(const absl::Status&)> DepthServiceImpl::UnaryFinisher(
    const char* rpc, grpc::ServerUnaryReactor* reactor, absl::Time start) const {
  metrics_->UnaryStarted(rpc);
  return [metrics = metrics_, &clock = clock_, rpc, reactor, start](const absl::Status& status) {
    metrics->RecordRequest(rpc, status.code(), MillisSince(clock, start) / 1e3);
    metrics->UnaryFinished(rpc);
    reactor->Finish(ToGrpcStatus(status));
  };
}

CallStart DepthServiceImpl::StartOf(grpc::CallbackServerContext* context) const {
  return CallStart{clock_.Now(), TransportDeadline(context, clock_),
                   [context] { return context->IsCancelled(); }};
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
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  const CallStart call = StartOf(context);
  auto finish = UnaryFinisher("EstimateStereo", reactor, call.start);
  absl::Status accepted = CheckAccepting();
  if (accepted.ok()) {
    accepted = executor_->TrySchedule([this, call, request, response, finish] {
      absl::StatusOr<DecodedStereo> decoded =
          DecodeStereo(env_, *request, request->options(), call);
      if (!decoded.ok()) {
        finish(decoded.status());
        return;
      }
      response->set_tag(request->tag());
      absl::Status submitted = SubmitStereo(
          env_, *std::move(decoded), response,
          [finish](absl::Status status, ComputedState) { finish(status); });
      if (!submitted.ok()) finish(submitted);
    });
  }
  if (!accepted.ok()) finish(accepted);
  return reactor;
}

grpc::ServerUnaryReactor* DepthServiceImpl::EstimateMono(grpc::CallbackServerContext* context,
                                                         const depth::v1::MonoRequest* request,
                                                         depth::v1::MonoResponse* response) {
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  const CallStart call = StartOf(context);
  auto finish = UnaryFinisher("EstimateMono", reactor, call.start);
  absl::Status accepted = CheckAccepting();
  if (accepted.ok()) {
    accepted = executor_->TrySchedule([this, call, request, response, finish] {
      absl::StatusOr<DecodedMono> decoded = DecodeMono(env_, *request, call);
      if (!decoded.ok()) {
        finish(decoded.status());
        return;
      }
      response->set_tag(request->tag());
      absl::Status submitted = SubmitMono(env_, *std::move(decoded), *request, response, finish);
      if (!submitted.ok()) finish(submitted);
    });
  }
  if (!accepted.ok()) finish(accepted);
  return reactor;
}

grpc::ServerUnaryReactor* DepthServiceImpl::GetServerInfo(grpc::CallbackServerContext* context,
                                                          const depth::v1::ServerInfoRequest*,
                                                          depth::v1::ServerInfo* response) {
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  absl::Status status = CheckAccepting();
  if (status.ok()) *response = info_;
  metrics_->RecordRequest("GetServerInfo", status.code(), 0);
  reactor->Finish(ToGrpcStatus(status));
  return reactor;
}

// One StreamStereo call: forwards gRPC's events to its StreamSession and the
// session's reads, writes and finish to gRPC. Deletes itself in OnDone, which
// gRPC calls only after Finish, itself called by the session only once
// nothing of the stream is left in the executor or the pipeline.
class DepthServiceImpl::StreamReactor final
    : public grpc::ServerBidiReactor<StereoRequest, StereoResponse>,
      private StreamSink {
 public:
  // `accepting` is read before the session's environment: SetReady publishes
  // the pipeline before the flag.
  StreamReactor(DepthServiceImpl* service, grpc::CallbackServerContext* context,
                const absl::Status& accepting)
      : service_(service),
        session_(Environment(*service), this, TransportDeadline(context, service->clock_)) {
    service_->metrics_->StreamOpened();
    session_.Start(accepting);
  }

  void OnReadDone(bool ok) override { session_.OnReadDone(ok); }
  void OnWriteDone(bool ok) override { session_.OnWriteDone(ok); }
  void OnCancel() override { session_.OnCancel(); }
  void OnDone() override {
    service_->metrics_->StreamClosed();
    delete this;
  }

 private:
  static StreamEnvironment Environment(const DepthServiceImpl& service) {
    return StreamEnvironment{service.env_, service.options_.stream_window};
  }

  void StartRead(StereoRequest* request) override { ServerBidiReactor::StartRead(request); }
  void StartWrite(const StereoResponse* response) override {
    ServerBidiReactor::StartWrite(response);
  }
  void Finish(const absl::Status& status) override {
    ServerBidiReactor::Finish(ToGrpcStatus(status));
  }

  DepthServiceImpl* const service_;
  StreamSession session_;
};

grpc::ServerBidiReactor<StereoRequest, StereoResponse>* DepthServiceImpl::StreamStereo(
    grpc::CallbackServerContext* context) {
  const absl::Status accepting = CheckAccepting();
  return new StreamReactor(this, context, accepting);
}

}  // namespace depth::server
