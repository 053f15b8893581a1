#include "client/stream_resume.h"

#include <algorithm>
#include <utility>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"

namespace depth::client {

absl::StatusOr<StreamResume> StreamResume::Create(ResumeOptions options) {
  if (options.reconnect_timeout < absl::ZeroDuration()) {
    return absl::InvalidArgumentError("reconnect_timeout: must be >= 0");
  }
  if (options.initial_backoff < absl::ZeroDuration()) {
    return absl::InvalidArgumentError("initial_backoff: must be >= 0");
  }
  if (options.max_backoff < options.initial_backoff) {
    return absl::InvalidArgumentError("max_backoff: must be >= initial_backoff");
  }
  if (!(options.backoff_multiplier >= 1)) {
    return absl::InvalidArgumentError("backoff_multiplier: must be >= 1");
  }
  if (!(options.jitter >= 0 && options.jitter <= 1)) {
    return absl::InvalidArgumentError("jitter: must be in [0, 1]");
  }
  StreamResume resume(std::move(options));
  resume.backoff_ = resume.options_.initial_backoff;
  return resume;
}

bool StreamResume::IsServerLoss(const absl::Status& status, bool cancelled_by_caller) {
  switch (status.code()) {
    case absl::StatusCode::kUnavailable:
      return true;
    case absl::StatusCode::kCancelled:
      return !cancelled_by_caller;
    case absl::StatusCode::kInternal:
    case absl::StatusCode::kUnknown:
      // What gRPC reports when the transport resets the call's stream.
      return absl::StrContains(status.message(), "RST_STREAM") ||
             absl::StrContains(status.message(), "Stream removed");
    default:
      return false;
  }
}

v1::StereoRequest StreamResume::FirstOfCall(v1::StereoRequest request) const {
  if (calibration_ && !request.has_calibration()) *request.mutable_calibration() = *calibration_;
  if (stream_options_) {
    if (!request.has_options()) {
      *request.mutable_options() = *stream_options_;
    } else {
      // The server takes these from a call's first message for the whole
      // call; a frame's own options are kept otherwise.
      v1::StereoOptions& options = *request.mutable_options();
      options.set_frame_policy(stream_options_->frame_policy());
      options.set_warm_start(stream_options_->warm_start());
      options.set_warm_start_iterations(stream_options_->warm_start_iterations());
      options.set_priority(stream_options_->priority());
    }
  }
  return request;
}

std::optional<v1::StereoRequest> StreamResume::Sent(v1::StereoRequest request) {
  if (frames_sent_ == 0) {
    if (request.has_options()) stream_options_ = request.options();
    if (request.has_calibration()) calibration_ = request.calibration();
  }
  unanswered_.push_back(SentFrame{frames_sent_++, request, call_open_});
  if (!call_open_) return std::nullopt;
  if (call_sent_++ == 0) return FirstOfCall(std::move(request));
  return request;
}

absl::StatusOr<v1::StereoResponse> StreamResume::Answered(v1::StereoResponse response) {
  if (response.frame_index() != call_answered_ || call_answered_ >= call_sent_ ||
      unanswered_.empty()) {
    return absl::InternalError(absl::StrCat(
        "the server answered frame ", response.frame_index(), " of its call, expected frame ",
        call_answered_, " of the ", call_sent_, " it was sent"));
  }
  ++call_answered_;
  response.set_frame_index(unanswered_.front().index);
  unanswered_.pop_front();
  if (response.dropped()) ++frames_dropped_;
  // The resumed call works: a later loss starts a new outage.
  outage_start_.reset();
  backoff_ = options_.initial_backoff;
  return response;
}

double StreamResume::RandomUnit() {
  if (options_.random_unit) return options_.random_unit();
  return absl::Uniform(bitgen_, 0.0, 1.0);
}

StreamResume::Verdict StreamResume::Lost(const absl::Status& status, bool cancelled_by_caller,
                                         absl::Time now) {
  call_open_ = false;
  if (options_.reconnect_timeout == absl::ZeroDuration() ||
      !IsServerLoss(status, cancelled_by_caller)) {
    return Verdict{false, absl::ZeroDuration(), status};
  }
  if (!outage_start_) outage_start_ = now;
  const absl::Time give_up = *outage_start_ + options_.reconnect_timeout;
  if (now >= give_up) {
    return Verdict{false, absl::ZeroDuration(),
                   absl::Status(status.code(),
                                absl::StrCat("gave up resuming the stream after ",
                                             absl::FormatDuration(absl::Trunc(now - *outage_start_, absl::Milliseconds(1))), " (",
                                             reconnects_, " resumes): ", status.message()))};
  }
  const double factor = 1 + options_.jitter * (2 * RandomUnit() - 1);
  const absl::Duration wait = std::min(backoff_ * factor, give_up - now);
  backoff_ = std::min(backoff_ * options_.backoff_multiplier, options_.max_backoff);
  return Verdict{true, wait, status};
}

StreamResume::Resumption StreamResume::Resume() {
  Resumption resumption;
  const bool latest =
      stream_options_ && stream_options_->frame_policy() == v1::FRAME_POLICY_LATEST;
  // LATEST: only the newest frame still matters.
  while (latest && unanswered_.size() > 1) {
    v1::StereoResponse dropped;
    dropped.set_tag(unanswered_.front().request.tag());
    dropped.set_frame_index(unanswered_.front().index);
    dropped.set_dropped(true);
    resumption.dropped.push_back(std::move(dropped));
    ++frames_dropped_;
    unanswered_.pop_front();
  }
  for (SentFrame& frame : unanswered_) {
    resumption.resend.push_back(resumption.resend.empty() ? FirstOfCall(frame.request)
                                                          : frame.request);
    frames_resent_ += frame.written;
    frame.written = true;
  }
  call_open_ = true;
  call_sent_ = resumption.resend.size();
  call_answered_ = 0;
  ++reconnects_;
  return resumption;
}

v1::StreamStats StreamResume::StreamStats(v1::StreamStats last_server) const {
  if (reconnects_ == 0) return last_server;
  last_server.set_frames(frames_sent_);
  last_server.set_dropped(frames_dropped_);
  return last_server;
}

}  // namespace depth::client
