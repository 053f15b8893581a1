#include "client/stereo_stream.h"

#include <algorithm>
#include <utility>

#include <google/protobuf/util/message_differencer.h>

#include "client/grpc_status.h"

namespace depth::client {

StereoStream::StereoStream(
    std::unique_ptr<grpc::ClientContext> context,
    std::unique_ptr<grpc::ClientReaderWriter<v1::StereoRequest, v1::StereoResponse>> stream,
    std::string target, const StreamOptions& options)
    : context_(std::move(context)),
      stream_(std::move(stream)),
      target_(std::move(target)),
      window_(std::max(1, options.window)) {}

StereoStream::~StereoStream() {
  if (finished_) return;
  context_->TryCancel();
  stream_->Finish();
}

absl::Status StereoStream::Write(const StereoFrame& frame, const StereoCallOptions& options) {
  absl::StatusOr<v1::StereoRequest> request = MakeStereoRequest(frame, options);
  if (!request.ok()) return request.status();
  // The server keeps the first frame's calibration for the whole stream: send
  // it once, and refuse a change here rather than after a round trip.
  if (!wrote_first_frame_) {
    if (request->has_calibration()) stream_calibration_ = request->calibration();
  } else if (request->has_calibration()) {
    if (!stream_calibration_ || !google::protobuf::util::MessageDifferencer::Equals(
                                    *stream_calibration_, request->calibration())) {
      return absl::InvalidArgumentError(
          "options.calibration: a stream's calibration is its first frame's and cannot change");
    }
    request->clear_calibration();
  }
  wrote_first_frame_ = true;
  {
    std::unique_lock<std::mutex> lock(mu_);
    if (writes_done_) return absl::FailedPreconditionError("Write after WritesDone");
    room_.wait(lock, [this] { return in_flight_ < window_ || ended_; });
    if (ended_) return absl::AbortedError("the stream has ended; Finish() tells why");
    ++in_flight_;
  }
  if (!stream_->Write(*request)) {
    return absl::AbortedError("the stream has ended; Finish() tells why");
  }
  return absl::OkStatus();
}

absl::StatusOr<std::optional<StereoResult>> StereoStream::Read() {
  v1::StereoResponse response;
  bool got = stream_->Read(&response);
  // The stats-only message follows the last answer: keep it and read the end.
  if (got && response.has_stream_stats()) {
    stats_ = response.stream_stats();
    got = stream_->Read(&response);
  }
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (got) {
      --in_flight_;
    } else {
      ended_ = true;
    }
  }
  room_.notify_all();
  if (!got) return std::nullopt;
  absl::StatusOr<StereoResult> result = DecodeStereoResponse(std::move(response));
  if (!result.ok()) return result.status();
  return std::optional<StereoResult>(*std::move(result));
}

absl::Status StereoStream::WritesDone() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (writes_done_) return absl::FailedPreconditionError("WritesDone called twice");
    writes_done_ = true;
  }
  // A false return means the call already ended; Finish reports why.
  stream_->WritesDone();
  return absl::OkStatus();
}

absl::Status StereoStream::Finish() {
  if (finished_) return absl::FailedPreconditionError("Finish called twice");
  finished_ = true;
  return FromGrpcStatus(stream_->Finish(), target_);
}

void StereoStream::Cancel() { context_->TryCancel(); }

int StereoStream::InFlight() const {
  std::lock_guard<std::mutex> lock(mu_);
  return in_flight_;
}

}  // namespace depth::client
