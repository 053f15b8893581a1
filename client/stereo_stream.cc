#include "client/stereo_stream.h"

#include <algorithm>
#include <utility>

#include <google/protobuf/util/message_differencer.h>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"

namespace depth::client {
namespace {

absl::Status Ended() { return absl::AbortedError("the stream has ended; Finish() tells why"); }

}  // namespace

StereoStream::StereoStream(StreamCallOpener open, StreamResume resume,
                           const StreamOptions& options)
    : open_(std::move(open)),
      window_(std::max(1, options.window)),
      on_resume_(options.on_resume),
      resume_(std::move(resume)),
      call_(open_()) {}

StereoStream::~StereoStream() {
  if (call_ != nullptr) call_->Cancel();
  if (resender_.joinable()) resender_.join();
  if (!finished_ && call_ != nullptr) call_->Finish().IgnoreError();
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
    if (ended_) return Ended();
    ++in_flight_;
  }
  // Recording the frame and writing it are one step against a resume, which
  // re-sends every recorded frame not answered: nothing goes twice.
  std::lock_guard<std::mutex> write_lock(write_mu_);
  std::optional<v1::StereoRequest> to_write;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (ended_) return Ended();
    to_write = resume_.Sent(*std::move(request));
  }
  // A failed write is the reader's to resume (or to report).
  if (to_write && call_ != nullptr) call_->Write(*to_write);
  return absl::OkStatus();
}

absl::StatusOr<std::optional<StereoResult>> StereoStream::Read() {
  while (true) {
    std::shared_ptr<StreamCall> call;
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (!ready_.empty()) {
        v1::StereoResponse response = std::move(ready_.front());
        ready_.pop_front();
        --in_flight_;
        room_.notify_all();
        absl::StatusOr<StereoResult> result = DecodeStereoResponse(std::move(response));
        if (!result.ok()) return result.status();
        return std::optional<StereoResult>(*std::move(result));
      }
      if (ended_) return std::nullopt;
      call = call_;
    }
    v1::StereoResponse response;
    if (call == nullptr || !call->Read(&response)) {
      if (!ResumeAfterEnd()) return std::nullopt;
      continue;
    }
    // The stats-only message follows the last answer: keep it and read the end.
    if (response.has_stream_stats()) {
      std::lock_guard<std::mutex> lock(mu_);
      stats_ = resume_.StreamStats(response.stream_stats());
      continue;
    }
    absl::StatusOr<v1::StereoResponse> answered;
    {
      std::lock_guard<std::mutex> lock(mu_);
      answered = resume_.Answered(std::move(response));
      if (answered.ok()) {
        --in_flight_;
      } else {
        EndLocked(answered.status());
      }
    }
    room_.notify_all();
    if (!answered.ok()) {
      call->Cancel();
      return answered.status();
    }
    absl::StatusOr<StereoResult> result = DecodeStereoResponse(*std::move(answered));
    if (!result.ok()) return result.status();
    return std::optional<StereoResult>(*std::move(result));
  }
}

void StereoStream::EndLocked(absl::Status status) {
  if (!ended_) final_ = std::move(status);
  ended_ = true;
  room_.notify_all();
}

bool StereoStream::ResumeAfterEnd() {
  const absl::Time lost_at = absl::Now();
  absl::Status status;
  StreamResume::Verdict verdict;
  {
    // No writer is on the call while it is finished and dropped.
    std::lock_guard<std::mutex> write_lock(write_mu_);
    if (call_ != nullptr) status = call_->Finish();
    std::lock_guard<std::mutex> lock(mu_);
    call_ = nullptr;
    if (status.ok()) {
      const size_t unanswered = resume_.unanswered();
      EndLocked(unanswered == 0
                    ? absl::OkStatus()
                    : absl::DataLossError(absl::StrCat("the stream ended with ", unanswered,
                                                       " frames unanswered")));
      return false;
    }
    verdict = resume_.Lost(status, cancelled_, lost_at);
    if (!verdict.resume) {
      EndLocked(verdict.status);
      return false;
    }
  }
  {
    std::unique_lock<std::mutex> lock(mu_);
    if (cancelled_cv_.wait_for(lock, absl::ToChronoNanoseconds(verdict.wait),
                               [this] { return cancelled_; })) {
      EndLocked(absl::CancelledError("the stream was cancelled while resuming"));
      return false;
    }
  }
  // The re-sends go from a thread of their own: the server may stop reading
  // them until this thread reads its answers (a window larger than the
  // server's), and writing them here would then never end.
  if (resender_.joinable()) resender_.join();  // its call has ended: it is done
  uint64_t generation = 0;
  {
    std::lock_guard<std::mutex> lock(mu_);
    generation = call_generation_;
  }
  resender_ = std::thread([this, status, lost_at] { OpenAndResend(status, lost_at); });
  std::unique_lock<std::mutex> lock(mu_);
  installed_.wait(lock, [&] { return call_generation_ != generation; });
  return true;
}

void StereoStream::OpenAndResend(const absl::Status& lost, absl::Time lost_at) {
  // Holding write_mu_ from the new call's start to the last re-send keeps
  // the caller's next frames behind the re-sent ones.
  std::lock_guard<std::mutex> write_lock(write_mu_);
  std::shared_ptr<StreamCall> call = open_();
  StreamResume::Resumption resumption;
  bool writes_done = false;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (cancelled_) call->Cancel();
    resumption = resume_.Resume();
    for (v1::StereoResponse& dropped : resumption.dropped) ready_.push_back(std::move(dropped));
    writes_done = writes_done_;
    call_ = call;
    ++call_generation_;
  }
  installed_.notify_all();
  // A failed write shows as the new call's end, resumed in turn.
  for (const v1::StereoRequest& request : resumption.resend) {
    if (!call->Write(request)) break;
  }
  if (writes_done) call->WritesDone();
  if (on_resume_) {
    on_resume_(ResumeEvent{lost, reconnects(), resumption.resend.size(),
                           resumption.dropped.size(), absl::Now() - lost_at});
  }
}

absl::Status StereoStream::WritesDone() {
  std::lock_guard<std::mutex> write_lock(write_mu_);
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (writes_done_) return absl::FailedPreconditionError("WritesDone called twice");
    writes_done_ = true;
  }
  // Without a call, the resume half-closes its successor.
  if (call_ != nullptr) call_->WritesDone();
  return absl::OkStatus();
}

absl::Status StereoStream::Finish() {
  if (finished_) return absl::FailedPreconditionError("Finish called twice");
  finished_ = true;
  std::lock_guard<std::mutex> write_lock(write_mu_);
  std::shared_ptr<StreamCall> call;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (ended_) return final_;
    call = std::move(call_);
  }
  // The caller stops before the end: the current call's status, no resume.
  absl::Status status = call != nullptr ? call->Finish() : absl::CancelledError("stream cancelled");
  std::lock_guard<std::mutex> lock(mu_);
  EndLocked(std::move(status));
  return final_;
}

void StereoStream::Cancel() {
  std::shared_ptr<StreamCall> call;
  {
    std::lock_guard<std::mutex> lock(mu_);
    cancelled_ = true;
    call = call_;
  }
  cancelled_cv_.notify_all();
  room_.notify_all();
  if (call != nullptr) call->Cancel();
}

int StereoStream::InFlight() const {
  std::lock_guard<std::mutex> lock(mu_);
  return in_flight_;
}

int StereoStream::reconnects() const {
  std::lock_guard<std::mutex> lock(mu_);
  return resume_.reconnects();
}

}  // namespace depth::client
