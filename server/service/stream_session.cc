#include "server/service/stream_session.h"

#include <algorithm>
#include <utility>

#include <google/protobuf/util/message_differencer.h>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "server/codec/responses.h"

namespace depth::server {
namespace {

using depth::v1::StereoRequest;
using depth::v1::StereoResponse;

// Mean absolute difference of 1/8-size gray views, in gray levels, above
// which a stream's scene counts as changed and warm start resets.
constexpr double kSceneChangeGrayLevels = 12.0;

cv::Mat SceneThumbnail(const cv::Mat& image) {
  cv::Mat gray, small;
  if (image.channels() == 3) {
    cv::cvtColor(image, gray, cv::COLOR_RGB2GRAY);
  } else {
    image.convertTo(gray, CV_8U, image.depth() == CV_16U ? 1.0 / 257 : 1.0);
  }
  cv::resize(gray, small, cv::Size(std::max(1, image.cols / 8), std::max(1, image.rows / 8)), 0, 0,
             cv::INTER_AREA);
  return small;
}

bool SceneChanged(const cv::Mat& before, const cv::Mat& after) {
  if (before.size() != after.size()) return true;
  cv::Mat difference;
  cv::absdiff(before, after, difference);
  return cv::mean(difference)[0] > kSceneChangeGrayLevels;
}

double MillisSince(absl::Time start) { return absl::ToDoubleMilliseconds(absl::Now() - start); }

void AddTimings(const depth::v1::Timings& t, depth::v1::Timings* sum) {
  sum->set_decode_ms(sum->decode_ms() + t.decode_ms());
  sum->set_queue_ms(sum->queue_ms() + t.queue_ms());
  sum->set_vfm_ms(sum->vfm_ms() + t.vfm_ms());
  sum->set_stereo_ms(sum->stereo_ms() + t.stereo_ms());
  sum->set_encode_ms(sum->encode_ms() + t.encode_ms());
  sum->set_total_ms(sum->total_ms() + t.total_ms());
}

absl::Status InFrame(uint64_t index, const absl::Status& status) {
  return absl::Status(status.code(), absl::StrCat("frame ", index, ": ", status.message()));
}

}  // namespace

StreamSession::StreamSession(const StreamEnvironment& environment, StreamSink* sink,
                             absl::Time call_deadline)
    : env_(environment), sink_(sink), call_deadline_(call_deadline) {}

StreamSession::~StreamSession() {
  // Finish may come from a pipeline worker or the executor, whose thread may
  // still hold mu_ when the call ends elsewhere: wait for it to leave.
  absl::MutexLock lock(&mu_);
}

void StreamSession::Start(const absl::Status& accepting) {
  absl::MutexLock lock(&mu_);
  if (!accepting.ok()) {
    FailLocked(accepting);
    MaybeFinishLocked();
    return;
  }
  StartReadLocked();
}

size_t StreamSession::OutstandingLocked() const { return frames_read_ - next_write_; }

void StreamSession::StartReadLocked() {
  reading_ = true;
  request_.Clear();
  sink_->StartRead(&request_);
}

void StreamSession::MaybeReadLocked() {
  if (!reading_ && !reads_done_ && failed_.ok() && OutstandingLocked() < env_.stream_window) {
    StartReadLocked();
  }
}

absl::Time StreamSession::FrameDeadline(const depth::v1::StereoOptions& options,
                                        absl::Time start) const {
  absl::Time deadline = call_deadline_;
  if (options.latency_budget_ms() > 0) {
    deadline = std::min(deadline, start + absl::Milliseconds(options.latency_budget_ms()));
  }
  return deadline;
}

void StreamSession::OnReadDone(bool ok) {
  absl::MutexLock lock(&mu_);
  reading_ = false;
  if (!ok) {
    reads_done_ = true;
  } else if (failed_.ok()) {
    ReadFrame read{frames_read_, absl::Now(), std::move(request_)};
    if (read.index == 0) {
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
  decoding_ = true;
  auto read = std::make_shared<ReadFrame>(std::move(to_decode_.front()));
  to_decode_.pop_front();
  env_.executor->Schedule([this, read] { Decode(std::move(*read)); });
}

void StreamSession::Decode(ReadFrame read) {
  depth::v1::StereoOptions options;
  bool warm_start = false;
  {
    absl::MutexLock lock(&mu_);
    options = read.request.has_options() ? read.request.options() : stream_options_;
    warm_start = stream_options_.warm_start();
  }
  // The expensive part, outside the lock.
  absl::StatusOr<PreparedStereo> prepared = PrepareStereo(read.request, options, env_.limits);
  cv::Mat thumbnail;
  if (prepared.ok() && warm_start) thumbnail = SceneThumbnail(prepared->job.input.left_rgb);

  absl::MutexLock lock(&mu_);
  decoding_ = false;
  if (!prepared.ok()) {
    FailLocked(InFrame(read.index, prepared.status()));
  } else if (failed_.ok()) {
    const cv::Size size = prepared->job.input.left_rgb.size();
    if (read.index == 0) frame_size_ = size;
    if (size != frame_size_) {
      FailLocked(InFrame(read.index, absl::InvalidArgumentError(absl::StrCat(
                                         "left: size ", size.width, "x", size.height,
                                         " differs from the stream's ", frame_size_.width, "x",
                                         frame_size_.height))));
    } else {
      Frame frame;
      frame.index = read.index;
      frame.start = read.start;
      frame.tag = read.request.tag();
      frame.decode_ms = MillisSince(read.start);
      frame.prepared = *std::move(prepared);
      frame.reset_temporal_state = read.request.reset_temporal_state();
      frame.options = std::move(options);
      frame.thumbnail = std::move(thumbnail);
      AcceptFrameLocked(std::move(frame));
    }
  }
  MaybeDecodeLocked();
  MaybeFinishLocked();
}

void StreamSession::AcceptFrameLocked(Frame frame) {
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
  SubmitLocked(std::move(frame));
}

void StreamSession::SubmitLocked(Frame frame) {
  StereoJob& job = frame.prepared.job;
  if (stream_options_.warm_start()) {
    const absl::StatusOr<double> scale = env_.pipeline->InferenceScale(job);
    if (frame.reset_temporal_state || last_thumbnail_.empty() ||
        !(scale.ok() && float(*scale) == last_inference_scale_) ||
        SceneChanged(last_thumbnail_, frame.thumbnail)) {
      last_disparity_low_.release();
    }
    if (!last_disparity_low_.empty()) {
      job.input.initial_disparity_low = last_disparity_low_;
      if (stream_options_.warm_start_iterations() > 0) {
        job.input.iterations = int(stream_options_.warm_start_iterations());
      }
      frame.warm_started = true;
    }
  }
  job.deadline = FrameDeadline(frame.options, frame.start);
  job.input.deadline = job.deadline;
  job.is_cancelled = [this] {
    absl::MutexLock lock(&mu_);
    return !failed_.ok();
  };
  const uint64_t index = frame.index;
  auto shared = std::make_shared<Frame>(std::move(frame));
  ++jobs_in_pipeline_;
  absl::Status s = env_.pipeline->SubmitStereo(
      shared->prepared.job, [this, shared](absl::StatusOr<StereoJobResult> result) {
        OnFrameComputed(*shared, std::move(result));
      });
  if (!s.ok()) {
    --jobs_in_pipeline_;
    FailLocked(InFrame(index, s));
  }
}

void StreamSession::OnFrameComputed(const Frame& frame, absl::StatusOr<StereoJobResult> result) {
  StereoResponse response;
  response.set_tag(frame.tag);
  response.set_frame_index(frame.index);
  response.set_warm_started(frame.warm_started);
  cv::Mat disparity_low;
  float inference_scale = 1;
  absl::Status status = result.status();
  if (result.ok()) {
    disparity_low = result->output.disparity_low;
    inference_scale = result->inference_scale;
    status = CompleteStereoResponse(*result, frame.prepared.plan,
                                    CallTimes{frame.start, frame.decode_ms}, *env_.info, &response);
    if (status.ok()) env_.metrics->RecordStereoCall(response.timings(), *result);
  }
  env_.metrics->RecordRequest("StreamStereo", status.code(), MillisSince(frame.start) / 1e3);
  absl::MutexLock lock(&mu_);
  --jobs_in_pipeline_;
  if (!status.ok()) {
    FailLocked(InFrame(frame.index, status));
  } else if (failed_.ok()) {
    ++frames_computed_;
    AddTimings(response.timings(), &timing_sum_);
    pending_[frame.index] = std::move(response);
    last_disparity_low_ = disparity_low;
    last_inference_scale_ = inference_scale;
    last_thumbnail_ = frame.thumbnail;
    WriteNextLocked();
  }
  if (!waiting_.empty() && failed_.ok()) {
    Frame next = std::move(waiting_.front());
    waiting_.pop_front();
    SubmitLocked(std::move(next));
  }
  MaybeFinishLocked();
}

void StreamSession::AnswerDroppedLocked(const Frame& frame) {
  StereoResponse response;
  response.set_tag(frame.tag);
  response.set_frame_index(frame.index);
  response.set_dropped(true);
  pending_[frame.index] = std::move(response);
  ++frames_dropped_;
  env_.metrics->RecordStreamFramesDropped(1);
  WriteNextLocked();
}

void StreamSession::OnWriteDone(bool ok) {
  absl::MutexLock lock(&mu_);
  writing_ = false;
  if (!ok) {
    FailLocked(absl::CancelledError("the client stopped receiving"));
  } else if (!stats_written_pending_) {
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
}

void StreamSession::MaybeFinishLocked() {
  if (finished_ || writing_ || jobs_in_pipeline_ > 0 || decoding_) return;
  if (!failed_.ok()) {
    finished_ = true;
    sink_->Finish(failed_);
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
    depth::v1::Timings* mean = stats->mutable_mean_timings();
    *mean = timing_sum_;
    if (frames_computed_ > 0) {
      const double n = double(frames_computed_);
      mean->set_decode_ms(mean->decode_ms() / n);
      mean->set_queue_ms(mean->queue_ms() / n);
      mean->set_vfm_ms(mean->vfm_ms() / n);
      mean->set_stereo_ms(mean->stereo_ms() / n);
      mean->set_encode_ms(mean->encode_ms() / n);
      mean->set_total_ms(mean->total_ms() / n);
    }
    writing_ = true;
    sink_->StartWrite(&stats_message_);
    return;
  }
  finished_ = true;
  sink_->Finish(absl::OkStatus());
}

}  // namespace depth::server
