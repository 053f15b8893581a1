#include "client/depth_client.h"

#include <chrono>
#include <utility>

#include "absl/strings/str_cat.h"
#include "client/channel.h"
#include "client/grpc_status.h"
#include "proto/wire/image_codec.h"

namespace depth::client {

absl::StatusOr<std::unique_ptr<DepthClient>> DepthClient::Create(const ClientOptions& options) {
  absl::StatusOr<std::shared_ptr<grpc::Channel>> channel = CreateChannel(options);
  if (!channel.ok()) return channel.status();
  return std::unique_ptr<DepthClient>(new DepthClient(options, *std::move(channel)));
}

namespace {

// One asynchronous EstimateStereo, owned by the completion queue's tag.
struct AsyncStereoCall {
  std::unique_ptr<grpc::ClientContext> context;
  std::unique_ptr<grpc::ClientAsyncResponseReader<v1::StereoResponse>> reader;
  v1::StereoResponse response;
  grpc::Status status;
  DepthClient::StereoCallback done;
};

// A StreamStereo call of the blocking stub.
class GrpcStreamCall final : public StreamCall {
 public:
  GrpcStreamCall(std::unique_ptr<grpc::ClientContext> context, v1::DepthService::Stub& stub,
                 const std::string& target)
      : context_(std::move(context)), stream_(stub.StreamStereo(context_.get())), target_(target) {}

  bool Write(const v1::StereoRequest& request) override { return stream_->Write(request); }
  void WritesDone() override { stream_->WritesDone(); }
  bool Read(v1::StereoResponse* response) override { return stream_->Read(response); }
  absl::Status Finish() override { return FromGrpcStatus(stream_->Finish(), target_); }
  void Cancel() override { context_->TryCancel(); }

 private:
  const std::unique_ptr<grpc::ClientContext> context_;
  const std::unique_ptr<grpc::ClientReaderWriter<v1::StereoRequest, v1::StereoResponse>> stream_;
  const std::string& target_;
};

}  // namespace

DepthClient::DepthClient(ClientOptions options, std::shared_ptr<grpc::Channel> channel)
    : options_(std::move(options)),
      channel_(std::move(channel)),
      stub_(v1::DepthService::NewStub(channel_)),
      health_stub_(grpc::health::v1::Health::NewStub(channel_)),
      completion_thread_([this] { RunCompletions(); }) {}

DepthClient::~DepthClient() {
  // Next() still delivers the pending calls, then reports the end.
  completions_.Shutdown();
  completion_thread_.join();
}

void DepthClient::RunCompletions() {
  void* tag = nullptr;
  bool ok = false;
  while (completions_.Next(&tag, &ok)) {
    std::unique_ptr<AsyncStereoCall> call(static_cast<AsyncStereoCall*>(tag));
    if (call->status.ok()) {
      call->done(DecodeStereoResponse(std::move(call->response)));
    } else {
      call->done(FromGrpcStatus(call->status, options_.target));
    }
  }
}

std::unique_ptr<grpc::ClientContext> DepthClient::NewContext(bool bounded) const {
  auto context = std::make_unique<grpc::ClientContext>();
  if (bounded && options_.deadline_ms > 0) {
    context->set_deadline(std::chrono::system_clock::now() +
                          std::chrono::milliseconds(options_.deadline_ms));
  }
  // Per-call metadata rather than call credentials: those are refused on
  // insecure channels, which trusted networks and tests use.
  if (!options_.bearer_token.empty()) {
    context->AddMetadata("authorization", absl::StrCat("Bearer ", options_.bearer_token));
  }
  if (!options_.client_id.empty()) context->AddMetadata("depth-client-id", options_.client_id);
  return context;
}

absl::StatusOr<StereoResult> DepthClient::EstimateStereo(const StereoFrame& frame,
                                                         const StereoCallOptions& options) {
  absl::StatusOr<v1::StereoRequest> request = MakeStereoRequest(frame, options);
  if (!request.ok()) return request.status();
  std::unique_ptr<grpc::ClientContext> context = NewContext(true);
  v1::StereoResponse response;
  const grpc::Status status = stub_->EstimateStereo(context.get(), *request, &response);
  if (!status.ok()) return FromGrpcStatus(status, options_.target);
  return DecodeStereoResponse(std::move(response));
}

absl::StatusOr<StereoResult> DepthClient::EstimateStereo(const cv::Mat& left,
                                                         const cv::Mat& right,
                                                         const StereoCallOptions& options) {
  absl::StatusOr<StereoFrame> frame = StereoFrameFromMats(left, right);
  if (!frame.ok()) return frame.status();
  return EstimateStereo(*frame, options);
}

void DepthClient::EstimateStereoAsync(const StereoFrame& frame,
                                      const StereoCallOptions& options,
                                      StereoCallback done) {
  absl::StatusOr<v1::StereoRequest> request = MakeStereoRequest(frame, options);
  if (!request.ok()) {
    done(request.status());
    return;
  }
  auto* call = new AsyncStereoCall{NewContext(true), nullptr, {}, {}, std::move(done)};
  // The request is serialized here; RunCompletions takes ownership of `call`.
  call->reader = stub_->AsyncEstimateStereo(call->context.get(), *request, &completions_);
  call->reader->Finish(&call->response, &call->status, call);
}

std::future<absl::StatusOr<StereoResult>> DepthClient::EstimateStereoAsync(
    const StereoFrame& frame, const StereoCallOptions& options) {
  auto promise = std::make_shared<std::promise<absl::StatusOr<StereoResult>>>();
  std::future<absl::StatusOr<StereoResult>> future = promise->get_future();
  EstimateStereoAsync(frame, options, [promise](absl::StatusOr<StereoResult> result) {
    promise->set_value(std::move(result));
  });
  return future;
}

absl::StatusOr<MonoResult> DepthClient::EstimateMono(const v1::Image& image,
                                                     const MonoCallOptions& options) {
  v1::MonoRequest request;
  request.set_tag(options.tag);
  *request.mutable_image() = image;
  request.set_encoding(options.encoding);
  request.set_png16_scale(options.png16_scale);
  request.set_priority(options.priority);
  request.set_model(options.model);
  std::unique_ptr<grpc::ClientContext> context = NewContext(true);
  v1::MonoResponse response;
  const grpc::Status status = stub_->EstimateMono(context.get(), request, &response);
  if (!status.ok()) return FromGrpcStatus(status, options_.target);
  return DecodeMonoResponse(std::move(response));
}

absl::StatusOr<MonoResult> DepthClient::EstimateMono(const cv::Mat& image,
                                                     const MonoCallOptions& options) {
  absl::StatusOr<v1::Image> encoded = wire::EncodeImage(image);
  if (!encoded.ok()) return encoded.status();
  return EstimateMono(*encoded, options);
}

absl::StatusOr<v1::ServerInfo> DepthClient::GetServerInfo() {
  std::unique_ptr<grpc::ClientContext> context = NewContext(true);
  v1::ServerInfo info;
  const grpc::Status status =
      stub_->GetServerInfo(context.get(), v1::ServerInfoRequest(), &info);
  if (!status.ok()) return FromGrpcStatus(status, options_.target);
  return info;
}

absl::StatusOr<grpc::health::v1::HealthCheckResponse::ServingStatus> DepthClient::Health(
    const std::string& service) {
  std::unique_ptr<grpc::ClientContext> context = NewContext(true);
  grpc::health::v1::HealthCheckRequest request;
  request.set_service(service);
  grpc::health::v1::HealthCheckResponse response;
  const grpc::Status status = health_stub_->Check(context.get(), request, &response);
  if (!status.ok()) return FromGrpcStatus(status, options_.target);
  return response.status();
}

absl::StatusOr<std::unique_ptr<StereoStream>> DepthClient::OpenStream(
    const StreamOptions& options) {
  ResumeOptions resume;
  resume.reconnect_timeout = absl::Milliseconds(options_.reconnect_timeout_ms);
  resume.initial_backoff = absl::Milliseconds(options_.retry.initial_backoff_ms);
  resume.max_backoff = absl::Milliseconds(options_.retry.max_backoff_ms);
  resume.backoff_multiplier = options_.retry.backoff_multiplier;
  absl::StatusOr<StreamResume> resumer = StreamResume::Create(std::move(resume));
  if (!resumer.ok()) return resumer.status();
  return std::make_unique<StereoStream>(
      [this]() -> std::unique_ptr<StreamCall> {
        return std::make_unique<GrpcStreamCall>(NewContext(false), *stub_, options_.target);
      },
      *std::move(resumer), options);
}

}  // namespace depth::client
