#include "server/service/depth_service.h"

#include <algorithm>
#include <chrono>
#include <utility>

#include "absl/time/clock.h"
#include "server/codec/mono_request.h"
#include "server/codec/responses.h"
#include "server/service/stream_session.h"

namespace depth::server {
namespace {

using depth::v1::StereoRequest;
using depth::v1::StereoResponse;

absl::Time CallDeadline(const grpc::CallbackServerContext* context) {
  const auto deadline = context->deadline();
  if (deadline == std::chrono::system_clock::time_point::max()) return absl::InfiniteFuture();
  return absl::FromChrono(deadline);
}

double MillisSince(absl::Time start) { return absl::ToDoubleMilliseconds(absl::Now() - start); }

}  // namespace

grpc::Status ToGrpcStatus(const absl::Status& status) {
  return grpc::Status(static_cast<grpc::StatusCode>(status.code()), std::string(status.message()));
}

DepthServiceImpl::DepthServiceImpl(const ServiceOptions& options, ServerMetrics* metrics,
                                   Executor* executor)
    : options_(options), metrics_(metrics), executor_(executor) {}

DepthServiceImpl::~DepthServiceImpl() { Stop(); }

void DepthServiceImpl::SetReady(std::unique_ptr<DepthPipeline> pipeline,
                                depth::v1::ServerInfo info) {
  pipeline_ = std::move(pipeline);
  info_ = std::move(info);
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
  return [metrics = metrics_, rpc, reactor, start](const absl::Status& status) {
    metrics->RecordRequest(rpc, status.code(), MillisSince(start) / 1e3);
    metrics->UnaryFinished(rpc);
    reactor->Finish(ToGrpcStatus(status));
  };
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
  const absl::Time start = absl::Now();
  auto finish = UnaryFinisher("EstimateStereo", reactor, start);
  if (absl::Status s = CheckAccepting(); !s.ok()) {
    finish(s);
    return reactor;
  }
  executor_->Schedule([this, context, request, response, start, finish = std::move(finish)] {
    DecodeAndSubmitStereo(context, request, response, start, finish);
  });
  return reactor;
}

void DepthServiceImpl::DecodeAndSubmitStereo(grpc::CallbackServerContext* context,
                                             const StereoRequest* request,
                                             StereoResponse* response, absl::Time start,
                                             std::function<void(const absl::Status&)> finish) {
  absl::StatusOr<PreparedStereo> prepared =
      PrepareStereo(*request, request->options(), options_.limits);
  if (!prepared.ok()) {
    finish(prepared.status());
    return;
  }
  const CallTimes times{start, MillisSince(start)};
  response->set_tag(request->tag());
  absl::Time deadline = CallDeadline(context);
  if (request->options().latency_budget_ms() > 0) {
    deadline = std::min(deadline, start + absl::Milliseconds(request->options().latency_budget_ms()));
  }
  prepared->job.deadline = prepared->job.input.deadline = deadline;
  prepared->job.is_cancelled = [context] { return context->IsCancelled(); };
  absl::Status submitted = pipeline_->SubmitStereo(
      std::move(prepared->job),
      [this, plan = prepared->plan, times, response, finish](absl::StatusOr<StereoJobResult> result) {
        absl::Status status = result.status();
        if (result.ok()) status = CompleteStereoResponse(*result, plan, times, info_, response);
        if (status.ok()) metrics_->RecordStereoCall(response->timings(), *result);
        finish(status);
      });
  if (!submitted.ok()) finish(submitted);
}

grpc::ServerUnaryReactor* DepthServiceImpl::EstimateMono(grpc::CallbackServerContext* context,
                                                         const depth::v1::MonoRequest* request,
                                                         depth::v1::MonoResponse* response) {
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  const absl::Time start = absl::Now();
  auto finish = UnaryFinisher("EstimateMono", reactor, start);
  if (absl::Status s = CheckAccepting(); !s.ok()) {
    finish(s);
    return reactor;
  }
  executor_->Schedule([this, context, request, response, start, finish = std::move(finish)] {
    DecodeAndSubmitMono(context, request, response, start, finish);
  });
  return reactor;
}

void DepthServiceImpl::DecodeAndSubmitMono(grpc::CallbackServerContext* context,
                                           const depth::v1::MonoRequest* request,
                                           depth::v1::MonoResponse* response, absl::Time start,
                                           std::function<void(const absl::Status&)> finish) {
  absl::StatusOr<cv::Mat> image = PrepareMono(*request, options_.limits);
  if (!image.ok()) {
    finish(image.status());
    return;
  }
  const CallTimes times{start, MillisSince(start)};
  response->set_tag(request->tag());
  absl::Status submitted = pipeline_->SubmitMono(
      std::move(*image), CallDeadline(context), [context] { return context->IsCancelled(); },
      [this, request, response, times, finish](absl::StatusOr<MonoJobResult> result) {
        absl::Status status = result.status();
        if (result.ok()) {
          status = CompleteMonoResponse(*result, request->encoding(), request->png16_scale(), times,
                                        info_, response);
          metrics_->RecordStage("vfm", result->vfm_ms / 1e3);
        }
        finish(status);
      });
  if (!submitted.ok()) finish(submitted);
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
      : service_(service), session_(Environment(*service), this, CallDeadline(context)) {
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
    StreamEnvironment env;
    env.pipeline = service.pipeline_.get();
    env.executor = service.executor_;
    env.metrics = service.metrics_;
    env.info = &service.info_;
    env.limits = service.options_.limits;
    env.stream_window = service.options_.stream_window;
    return env;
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
