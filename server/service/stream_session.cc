#include "server/service/stream_session.h"

#include <algorithm>
#include <utility>

#include <google/protobuf/util/message_differencer.h>

#include "absl/strings/str_cat.h"

namespace depth::server {
namespace {

using depth::v1::StereoRequest;
using depth::v1::StereoResponse;

absl::Status InFrame(uint64_t index, const absl::Status& status) {
  return absl::Status(status.code(), absl::StrCat("frame ", index, ": ", status.message()));
}

}  // namespace

StreamSession::StreamSession(const StreamEnvironment& environment, StreamSink* sink,
                             CallStart call)
    : env_(environment), sink_(sink), call_(std::move(call)) {}

StreamSession::~StreamSession() {
  // Finish may come from the executor, whose thread may still hold mu_ when
  // the call ends elsewhere: wait for it to leave.
  absl::MutexLock lock(&mu_);
}

void StreamSession::Start(const absl::Status& accepting) {
  absl::MutexLock lock(&mu_);
  if (finished_) return;  // drained before it started
  if (!accepting.ok()) {
    FailLocked(accepting);
    MaybeFinishLocked();
    return;
  }
  last_activity_ = env_.call.clock->Now();
  StartReadLocked();
}

size_t StreamSession::OutstandingLocked() const { return frames_read_ - next_write_; }

void StreamSession::StartReadLocked() {
  reading_ = true;
  request_.Clear();
  sink_->StartRead(&request_);
}

void StreamSession::MaybeReadLocked() {
  if (!reading_ && !reads_done_ && !draining_ && failed_.ok() &&
      OutstandingLocked() < env_.stream_window) {
    StartReadLocked();
  }
}

bool StreamSession::Failed() {
  absl::MutexLock lock(&mu_);
  return !failed_.ok();
}

void StreamSession::OnReadDone(bool ok) {
  absl::MutexLock lock(&mu_);
  reading_ = false;
  last_activity_ = env_.call.clock->Now();
  if (!ok) {
    reads_done_ = true;
  } else if (failed_.ok() && !draining_) {
    // (A frame arriving once the drain began is left unanswered: the client
    // re-sends it to the replica it resumes on.)
    ReadFrame read{frames_read_, env_.call.clock->Now(), std::move(request_)};
    if (read.index == 0) {
      stream_model_ = read.request.model();
      stream_options_ = read.request.options();
      policy_ = stream_options_.frame_policy();
      has_calibration_ = read.request.has_calibration();
      stream_calibration_ = read.request.calibration();
    } else if (read.request.has_calibration() &&
               (!has_calibration_ || !google::protobuf::util::MessageDifferencer::Equals(
                                         read.request.calibration(), stream_calibration_))) {
      FailLocked(InFrame(read.index, absl::InvalidArgumentError(
                                         "calibration: differs from the stream's first message's "
                                         "(a stream keeps one calibration)")));
    } else if (has_calibration_) {
      *read.request.mutable_calibration() = stream_calibration_;
    }
    if (failed_.ok() && env_.limiter != nullptr) {
      absl::StatusOr<InflightLimiter::Slot> slot = env_.limiter->Acquire(call_.caller.id);
      if (slot.ok()) {
        in_flight_.emplace(read.index, *std::move(slot));
      } else {
        FailLocked(InFrame(read.index, slot.status()));
      }
    }
    ++frames_read_;
    if (failed_.ok()) {
      to_decode_.push_back(std::move(read));
      MaybeDecodeLocked();
      MaybeReadLocked();
    }
  }
  MaybeFinishLocked();
}

void StreamSession::MaybeDecodeLocked() {
  if (decoding_ || to_decode_.empty() || !failed_.ok()) return;
  auto read = std::make_shared<ReadFrame>(std::move(to_decode_.front()));
  to_decode_.pop_front();
  const uint64_t index = read->index;
  absl::Status scheduled = env_.call.executor->TrySchedule(
      [this, read] { Decode(std::move(*read)); },
      ExecutorFlow(call_, stream_options_.priority()));
  if (scheduled.ok()) {
    decoding_ = true;
  } else {
    FailLocked(InFrame(index, scheduled));
  }
}

void StreamSession::Decode(ReadFrame read) {
  depth::v1::StereoOptions options;
  bool warm_start = false;
  std::string model;
  {
    absl::MutexLock lock(&mu_);
    options = read.request.has_options() ? read.request.options() : stream_options_;
    warm_start = stream_options_.warm_start();
    model = read.request.model().empty() ? stream_model_ : read.request.model();
  }
  // The version serving now answers this frame: a stream never pins one.
  absl::StatusOr<CallEnvironment> env = ForModel(env_.call, model);
  // The expensive part, outside the lock.
  const CallStart call{read.start, call_.deadline, [this] { return Failed(); }, call_.caller,
                       call_.flow_id};
  absl::StatusOr<DecodedStereo> decoded =
      env.ok() ? DecodeStereo(*env, read.request, options, call)
               : absl::StatusOr<DecodedStereo>(env.status());
  Frame frame;
  if (decoded.ok() && warm_start) {
    const StereoJob& job = decoded->prepared.job;
    frame.thumbnail = WarmStart::Thumbnail(job.input.left_rgb);
    // A failure here is SubmitStereo's to report.
    frame.inference_scale = float(env->pipeline->InferenceScale(job).value_or(0));
  }

  ToSubmit to_submit;
  {
    absl::MutexLock lock(&mu_);
    decoding_ = false;
    if (!decoded.ok()) {
      FailLocked(InFrame(read.index, decoded.status()));
    } else if (failed_.ok()) {
      const cv::Size size = decoded->prepared.job.input.left_rgb.size();
      if (read.index == 0) frame_size_ = size;
      if (size != frame_size_) {
        FailLocked(InFrame(read.index, absl::InvalidArgumentError(absl::StrCat(
                                           "left: size ", size.width, "x", size.height,
                                           " differs from the stream's ", frame_size_.width, "x",
                                           frame_size_.height))));
      } else {
        frame.index = read.index;
        frame.tag = read.request.tag();
        frame.priority = options.priority();
        frame.decoded = *std::move(decoded);
        frame.env = *std::move(env);
        frame.reset_temporal_state = read.request.reset_temporal_state();
        AcceptFrameLocked(std::move(frame), to_submit);
      }
    }
    MaybeDecodeLocked();
    MaybeFinishLocked();
  }
  // Past the lock the session may be finished and gone, unless a frame to
  // submit still counts in jobs_in_pipeline_.
  if (!to_submit.empty()) Submit(std::move(to_submit));
}

void StreamSession::AcceptFrameLocked(Frame frame, ToSubmit& to_submit) {
  if (jobs_in_pipeline_ > 0 && policy_ == depth::v1::FRAME_POLICY_LATEST) {
    for (const Frame& stale : waiting_) AnswerDroppedLocked(stale);
    waiting_.clear();
  }
  // Warm-started frames need their predecessor's result, so they go one by
  // one; cold ALL frames overlap in the pipeline.
  if (jobs_in_pipeline_ > 0 &&
      (policy_ == depth::v1::FRAME_POLICY_LATEST || stream_options_.warm_start())) {
    waiting_.push_back(std::move(frame));
    return;
  }
  to_submit.push_back(StartFrameLocked(std::move(frame)));
}

std::shared_ptr<StreamSession::Frame> StreamSession::StartFrameLocked(Frame frame) {
  if (stream_options_.warm_start()) {
    // Another model or version: its predecessor's state means nothing here.
    const std::string answering =
        frame.env.model ? absl::StrCat(frame.env.model->name, "@", frame.env.model->version) : "";
    const bool model_changed = answering != warm_model_;
    warm_model_ = answering;
    cv::Mat state = warm_start_.StateFor(frame.thumbnail, frame.inference_scale,
                                         frame.reset_temporal_state || model_changed);
    if (!state.empty()) {
      StereoInput& input = frame.decoded.prepared.job.input;
      input.initial_disparity_low = std::move(state);
      if (stream_options_.warm_start_iterations() > 0) {
        input.iterations = int(stream_options_.warm_start_iterations());
      }
      frame.warm_started = true;
    }
  }
  ++jobs_in_pipeline_;
  return std::make_shared<Frame>(std::move(frame));
}

void StreamSession::Submit(ToSubmit frames) {
  // Each frame still counts in jobs_in_pipeline_, so the stream cannot
  // finish (nor the session go) before the loop is done with it.
  for (std::shared_ptr<Frame>& frame : frames) {
    const uint64_t index = frame->index;
    absl::Status submitted =
        SubmitStereo(frame->env, std::move(frame->decoded), &frame->response,
                     [this, frame](absl::Status status, ComputedState state) {
                       OnFrameComputed(frame, std::move(status), std::move(state));
                     });
    if (!submitted.ok()) {
      absl::MutexLock lock(&mu_);
      --jobs_in_pipeline_;
      FailLocked(InFrame(index, submitted));
      MaybeFinishLocked();
    }
  }
}

void StreamSession::OnFrameComputed(const std::shared_ptr<Frame>& frame, absl::Status status,
                                    ComputedState state) {
  env_.call.metrics->RecordRequest(
      "StreamStereo", status.code(), MillisSince(*env_.call.clock, frame->decoded.times.start) / 1e3,
      RequestLabels{std::string(PriorityLabel(frame->priority)), call_.caller.metrics_tenant,
                    ModelLabel(frame->env)});
  ToSubmit to_submit;
  {
    absl::MutexLock lock(&mu_);
    --jobs_in_pipeline_;
    if (!status.ok()) {
      FailLocked(InFrame(frame->index, status));
    } else if (failed_.ok()) {
      StereoResponse& response = frame->response;
      response.set_tag(frame->tag);
      response.set_frame_index(frame->index);
      response.set_warm_started(frame->warm_started);
      ++frames_computed_;
      AddTimings(response.timings(), 1, &timing_sum_);
      warm_start_.Remember(std::move(state.disparity_low), state.inference_scale,
                           std::move(frame->thumbnail));
      pending_[frame->index] = std::move(response);
      WriteNextLocked();
    }
    if (!waiting_.empty() && failed_.ok()) {
      to_submit.push_back(StartFrameLocked(std::move(waiting_.front())));
      waiting_.pop_front();
    }
    MaybeFinishLocked();
  }
  if (!to_submit.empty()) Submit(std::move(to_submit));
}

void StreamSession::AnswerDroppedLocked(const Frame& frame) {
  StereoResponse response;
  response.set_tag(frame.tag);
  response.set_frame_index(frame.index);
  response.set_dropped(true);
  pending_[frame.index] = std::move(response);
  ++frames_dropped_;
  env_.call.metrics->RecordStreamFramesDropped(1);
  if (env_.observer != nullptr) env_.observer->OnStreamFrameDropped();
  WriteNextLocked();
}

void StreamSession::OnWriteDone(bool ok) {
  absl::MutexLock lock(&mu_);
  writing_ = false;
  last_activity_ = env_.call.clock->Now();
  if (!ok) {
    FailLocked(absl::CancelledError("the client stopped receiving"));
  } else if (!stats_written_pending_) {
    in_flight_.erase(next_write_);
    pending_.erase(next_write_++);
  }
  WriteNextLocked();
  MaybeReadLocked();
  MaybeFinishLocked();
}

void StreamSession::OnCancel() {
  absl::MutexLock lock(&mu_);
  FailLocked(absl::CancelledError("stream cancelled by the client"));
  MaybeFinishLocked();
}

void StreamSession::Drain() {
  absl::MutexLock lock(&mu_);
  draining_ = true;
  MaybeFinishLocked();
}

bool StreamSession::EndIfIdleSince(absl::Time since, const absl::Status& status) {
  absl::MutexLock lock(&mu_);
  if (finished_ || !failed_.ok() || last_activity_ > since || OutstandingLocked() > 0 ||
      writing_ || decoding_ || jobs_in_pipeline_ > 0 || !to_decode_.empty() ||
      !waiting_.empty()) {
    return false;
  }
  FailLocked(status);
  MaybeFinishLocked();
  return true;
}

void StreamSession::WriteNextLocked() {
  if (writing_ || !failed_.ok()) return;
  auto it = pending_.find(next_write_);
  if (it == pending_.end()) return;
  writing_ = true;
  sink_->StartWrite(&it->second);
}

void StreamSession::FailLocked(absl::Status status) {
  if (failed_.ok()) failed_ = std::move(status);
  waiting_.clear();
  to_decode_.clear();
  in_flight_.clear();  // nothing more is answered
}

void StreamSession::MaybeFinishLocked() {
  if (finished_ || writing_ || jobs_in_pipeline_ > 0 || decoding_) return;
  if (!failed_.ok()) {
    finished_ = true;
    sink_->Finish(failed_);
    return;
  }
  if (draining_ && !reads_done_ && to_decode_.empty() && waiting_.empty() &&
      OutstandingLocked() == 0) {
    // Every frame read is answered; a pending read is left to the end of the call.
    finished_ = true;
    sink_->Finish(absl::UnavailableError("server draining"));
    return;
  }
  if (!reads_done_ || reading_ || !to_decode_.empty() || !waiting_.empty() ||
      OutstandingLocked() > 0) {
    return;
  }
  if (!stats_written_pending_) {
    // Every frame answered: one last message with the stream's statistics.
    stats_written_pending_ = true;
    depth::v1::StreamStats* stats = stats_message_.mutable_stream_stats();
    stats->set_frames(frames_read_);
    stats->set_dropped(frames_dropped_);
    if (frames_computed_ > 0) {
      AddTimings(timing_sum_, 1.0 / double(frames_computed_), stats->mutable_mean_timings());
    }
    writing_ = true;
    sink_->StartWrite(&stats_message_);
    return;
  }
  finished_ = true;
  sink_->Finish(absl::OkStatus());
}

}  // namespace depth::server
