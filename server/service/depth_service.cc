#include "server/service/depth_service.h"

#include <algorithm>
#include <chrono>
#include <map>
#include <deque>
#include <utility>

#include "absl/base/thread_annotations.h"
#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include <opencv2/imgproc.hpp>

#include "proto/wire/map_codec.h"

namespace depth::server {
namespace {

using depth::v1::StereoRequest;
using depth::v1::StereoResponse;

absl::Time CallDeadline(const grpc::CallbackServerContext* context) {
  const auto deadline = context->deadline();
  if (deadline == std::chrono::system_clock::time_point::max()) return absl::InfiniteFuture();
  return absl::FromChrono(deadline);
}

// Mean absolute difference of 1/8-size gray views, in gray levels, above
// which a stream's scene counts as changed and warm start resets.
constexpr double kSceneChangeGrayLevels = 12.0;

cv::Mat SceneThumbnail(const cv::Mat& rgb) {
  cv::Mat gray, small;
  cv::cvtColor(rgb, gray, cv::COLOR_RGB2GRAY);
  cv::resize(gray, small, cv::Size(std::max(1, rgb.cols / 8), std::max(1, rgb.rows / 8)), 0, 0,
             cv::INTER_AREA);
  return small;
}

bool SceneChanged(const cv::Mat& before, const cv::Mat& after) {
  if (before.size() != after.size()) return true;
  cv::Mat difference;
  cv::absdiff(before, after, difference);
  return cv::mean(difference)[0] > kSceneChangeGrayLevels;
}

// The tighter of the call's deadline and the request's latency budget
// counted from `start`; it bounds queueing and refinement alike.
absl::Time StereoDeadline(const grpc::CallbackServerContext* context,
                          const depth::v1::StereoOptions& options, absl::Time start) {
  absl::Time deadline = CallDeadline(context);
  if (options.latency_budget_ms() > 0) {
    deadline = std::min(deadline, start + absl::Milliseconds(options.latency_budget_ms()));
  }
  return deadline;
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

}  // namespace

grpc::Status ToGrpcStatus(const absl::Status& status) {
  return grpc::Status(static_cast<grpc::StatusCode>(status.code()), std::string(status.message()));
}

DepthServiceImpl::DepthServiceImpl(const ServiceOptions& options, ServerMetrics* metrics)
    : options_(options), metrics_(metrics) {}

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

// Finishes a stereo job into a response: maps, timings, identity, metrics.
// Returns the status the call ends with.
static absl::Status CompleteStereo(absl::StatusOr<StereoJobResult> result, const ResponsePlan& plan,
                                   double decode_ms, absl::Time start,
                                   const depth::v1::ServerInfo& info, ServerMetrics* metrics,
                                   StereoResponse* response) {
  if (!result.ok()) return result.status();
  const absl::Time encode_start = absl::Now();
  if (absl::Status s = FillStereoResponse(*result, plan, response); !s.ok()) return s;
  depth::v1::Timings* t = response->mutable_timings();
  t->set_decode_ms(decode_ms);
  t->set_queue_ms(result->queue_ms);
  t->set_vfm_ms(result->vfm_ms);
  t->set_stereo_ms(result->stereo_ms);
  t->set_encode_ms(MillisSince(encode_start));
  t->set_total_ms(MillisSince(start));
  *response->mutable_stereo_model() = info.stereo_model();
  if (result->vfm_ms > 0) *response->mutable_vfm_model() = info.vfm_model();
  metrics->RecordStage("decode", t->decode_ms() / 1e3);
  metrics->RecordStage("queue", t->queue_ms() / 1e3);
  if (result->vfm_ms > 0) metrics->RecordStage("vfm", t->vfm_ms() / 1e3);
  metrics->RecordStage("stereo", t->stereo_ms() / 1e3);
  metrics->RecordStage("encode", t->encode_ms() / 1e3);
  if (result->output.iterations_run > 0) {
    metrics->RecordIterations(result->output.iterations_run, result->output.budget_cut);
  }
  return absl::OkStatus();
}

grpc::ServerUnaryReactor* DepthServiceImpl::EstimateStereo(grpc::CallbackServerContext* context,
                                                           const StereoRequest* request,
                                                           StereoResponse* response) {
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  const absl::Time start = absl::Now();
  const auto finish = UnaryFinisher("EstimateStereo", reactor, start);
  if (absl::Status s = CheckAccepting(); !s.ok()) {
    finish(s);
    return reactor;
  }
  absl::StatusOr<PreparedStereo> prepared =
      PrepareStereo(*request, request->options(), options_.limits);
  if (!prepared.ok()) {
    finish(prepared.status());
    return reactor;
  }
  const double decode_ms = MillisSince(start);
  response->set_tag(request->tag());
  prepared->job.deadline = StereoDeadline(context, request->options(), start);
  prepared->job.input.deadline = prepared->job.deadline;
  prepared->job.is_cancelled = [context] { return context->IsCancelled(); };
  const ResponsePlan plan = prepared->plan;
  absl::Status submitted = pipeline_->SubmitStereo(
      std::move(prepared->job),
      [this, plan, decode_ms, start, response, finish](absl::StatusOr<StereoJobResult> result) {
        finish(CompleteStereo(std::move(result), plan, decode_ms, start, info_, metrics_, response));
      });
  if (!submitted.ok()) finish(submitted);
  return reactor;
}

grpc::ServerUnaryReactor* DepthServiceImpl::EstimateMono(grpc::CallbackServerContext* context,
                                                         const depth::v1::MonoRequest* request,
                                                         depth::v1::MonoResponse* response) {
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  const absl::Time start = absl::Now();
  const auto finish = UnaryFinisher("EstimateMono", reactor, start);
  if (absl::Status s = CheckAccepting(); !s.ok()) {
    finish(s);
    return reactor;
  }
  if (!depth::v1::MapEncoding_IsValid(request->encoding())) {
    finish(absl::InvalidArgumentError(absl::StrCat("encoding: unknown value ", request->encoding())));
    return reactor;
  }
  if (!request->has_image()) {
    finish(absl::InvalidArgumentError("image: missing"));
    return reactor;
  }
  absl::StatusOr<cv::Mat> image = DecodeImage(request->image(), "image", options_.limits.image);
  if (!image.ok()) {
    finish(image.status());
    return reactor;
  }
  if (absl::Status fits =
          CheckResponseFits(1, request->encoding(), image->cols, image->rows,
                            int64_t(request->tag().size()), options_.limits);
      !fits.ok()) {
    finish(fits);
    return reactor;
  }
  const double decode_ms = MillisSince(start);
  response->set_tag(request->tag());
  absl::Status submitted = pipeline_->SubmitMono(
      std::move(*image), CallDeadline(context), [context] { return context->IsCancelled(); },
      [this, request, response, decode_ms, start, finish](absl::StatusOr<MonoJobResult> result) {
        if (!result.ok()) {
          finish(result.status());
          return;
        }
        const absl::Time encode_start = absl::Now();
        absl::StatusOr<depth::v1::Map> mono =
            wire::EncodeMap(result->mono, request->encoding(), request->png16_scale());
        if (mono.ok()) *response->mutable_mono() = *std::move(mono);
        response->set_raw_min(result->raw_min);
        response->set_raw_max(result->raw_max);
        depth::v1::Timings* t = response->mutable_timings();
        t->set_decode_ms(decode_ms);
        t->set_queue_ms(result->queue_ms);
        t->set_vfm_ms(result->vfm_ms);
        t->set_encode_ms(MillisSince(encode_start));
        t->set_total_ms(MillisSince(start));
        *response->mutable_vfm_model() = info_.vfm_model();
        metrics_->RecordStage("vfm", t->vfm_ms() / 1e3);
        finish(mono.status());
      });
  if (!submitted.ok()) finish(submitted);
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

// One StreamStereo call. Frames are read while fewer than `stream_window` are
// outstanding (read, not yet answered), so a slow client bounds server memory.
// ALL submits every frame at once (several frames of a stream are in the
// pipeline together: VFM of frame k+1 runs while stereo computes frame k);
// LATEST keeps one frame computing and at most one waiting, replacing (and
// answering as dropped) a waiting frame when a newer one arrives. With warm
// start, a frame refines from its predecessor's low-resolution disparity, so
// the stream's frames are computed one after the other; a scene change (mean
// thumbnail difference) or reset_temporal_state starts cold again. Responses
// are written one at a time in frame order. The reactor deletes itself in
// OnDone, which gRPC calls only after Finish, itself called only once no job
// of the stream is left in the pipeline.
class DepthServiceImpl::StreamReactor final
    : public grpc::ServerBidiReactor<StereoRequest, StereoResponse> {
 public:
  StreamReactor(DepthServiceImpl* service, grpc::CallbackServerContext* context)
      : service_(service), context_(context) {
    service_->metrics_->StreamOpened();
    absl::MutexLock lock(&mu_);
    if (absl::Status s = service_->CheckAccepting(); !s.ok()) {
      FailLocked(s);
      return;
    }
    StartReadLocked();
  }

  void OnReadDone(bool ok) override {
    absl::MutexLock lock(&mu_);
    reading_ = false;
    if (!ok) {
      reads_done_ = true;
    } else if (failed_.ok()) {
      AcceptFrameLocked();
      MaybeReadLocked();
    }
    MaybeFinishLocked();
  }

  void OnWriteDone(bool ok) override {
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

  void OnCancel() override {
    absl::MutexLock lock(&mu_);
    FailLocked(absl::CancelledError("stream cancelled by the client"));
    MaybeFinishLocked();
  }

  void OnDone() override {
    service_->metrics_->StreamClosed();
    // Finish may come from a pipeline worker (OnFrameComputed), whose thread
    // still holds mu_ when gRPC runs OnDone elsewhere: wait for it to leave.
    // Found by TSan: the reactor was deleted under the worker's lock.
    { absl::MutexLock lock(&mu_); }
    delete this;
  }

 private:
  struct Frame {
    uint64_t index = 0;
    PreparedStereo prepared;
    std::string tag;
    absl::Time start;
    double decode_ms = 0;
    // Small gray copy of the left view for the scene-change test.
    cv::Mat thumbnail;
    bool reset_temporal_state = false;
    bool warm_started = false;
    depth::v1::StereoOptions options;  // the frame's effective options
  };

  size_t OutstandingLocked() const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    return frames_read_ - next_write_;
  }

  void StartReadLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    reading_ = true;
    request_.Clear();
    StartRead(&request_);
  }

  void MaybeReadLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    if (!reading_ && !reads_done_ && failed_.ok() &&
        OutstandingLocked() < service_->options_.stream_window) {
      StartReadLocked();
    }
  }

  void AcceptFrameLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    Frame frame;
    frame.index = frames_read_;
    frame.start = absl::Now();
    frame.tag = request_.tag();
    if (frames_read_ == 0) {
      stream_options_ = request_.options();
      policy_ = stream_options_.frame_policy();
    }
    ++frames_read_;
    const depth::v1::StereoOptions& options =
        request_.has_options() ? request_.options() : stream_options_;
    absl::StatusOr<PreparedStereo> prepared =
        PrepareStereo(request_, options, service_->options_.limits);
    if (!prepared.ok()) {
      FailLocked(absl::Status(prepared.status().code(),
                              absl::StrCat("frame ", frame.index, ": ", prepared.status().message())));
      return;
    }
    const cv::Size size = prepared->job.input.left_rgb.size();
    if (frame.index == 0) {
      frame_size_ = size;
    } else if (size != frame_size_) {
      FailLocked(absl::InvalidArgumentError(
          absl::StrCat("frame ", frame.index, ": left: size ", size.width, "x", size.height,
                       " differs from the stream's ", frame_size_.width, "x", frame_size_.height)));
      return;
    }
    frame.decode_ms = MillisSince(frame.start);
    frame.prepared = *std::move(prepared);
    frame.reset_temporal_state = request_.reset_temporal_state();
    frame.options = options;
    if (stream_options_.warm_start()) {
      frame.thumbnail = SceneThumbnail(frame.prepared.job.input.left_rgb);
    }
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

  void SubmitLocked(Frame frame) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    StereoJob& job = frame.prepared.job;
    if (stream_options_.warm_start()) {
      if (frame.reset_temporal_state || last_thumbnail_.empty() ||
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
    job.deadline = StereoDeadline(context_, frame.options, frame.start);
    job.input.deadline = job.deadline;
    job.is_cancelled = [this] {
      absl::MutexLock lock(&mu_);
      return !failed_.ok();
    };
    const uint64_t index = frame.index;
    auto shared = std::make_shared<Frame>(std::move(frame));
    ++jobs_in_pipeline_;
    absl::Status s = service_->pipeline_->SubmitStereo(
        shared->prepared.job, [this, shared](absl::StatusOr<StereoJobResult> result) {
          OnFrameComputed(*shared, std::move(result));
        });
    if (!s.ok()) {
      --jobs_in_pipeline_;
      FailLocked(absl::Status(s.code(), absl::StrCat("frame ", index, ": ", s.message())));
    }
  }

  void OnFrameComputed(const Frame& frame, absl::StatusOr<StereoJobResult> result) {
    StereoResponse response;
    response.set_tag(frame.tag);
    response.set_frame_index(frame.index);
    response.set_warm_started(frame.warm_started);
    cv::Mat disparity_low;
    if (result.ok()) disparity_low = result->output.disparity_low;
    absl::Status status = CompleteStereo(std::move(result), frame.prepared.plan, frame.decode_ms,
                                         frame.start, service_->info_, service_->metrics_,
                                         &response);
    service_->metrics_->RecordRequest("StreamStereo", status.code(), MillisSince(frame.start) / 1e3);
    absl::MutexLock lock(&mu_);
    --jobs_in_pipeline_;
    if (!status.ok()) {
      FailLocked(absl::Status(status.code(),
                              absl::StrCat("frame ", frame.index, ": ", status.message())));
    } else if (failed_.ok()) {
      ++frames_computed_;
      AddTimings(response.timings(), &timing_sum_);
      pending_[frame.index] = std::move(response);
      last_disparity_low_ = disparity_low;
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

  void AnswerDroppedLocked(const Frame& frame) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    StereoResponse response;
    response.set_tag(frame.tag);
    response.set_frame_index(frame.index);
    response.set_dropped(true);
    pending_[frame.index] = std::move(response);
    ++frames_dropped_;
    service_->metrics_->RecordStreamFramesDropped(1);
    WriteNextLocked();
  }

  void WriteNextLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    if (writing_ || !failed_.ok()) return;
    auto it = pending_.find(next_write_);
    if (it == pending_.end()) return;
    writing_ = true;
    StartWrite(&it->second);
  }

  void FailLocked(absl::Status status) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    if (failed_.ok()) failed_ = std::move(status);
    waiting_.clear();
  }

  void MaybeFinishLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    if (finished_ || writing_ || jobs_in_pipeline_ > 0) return;
    if (!failed_.ok()) {
      finished_ = true;
      Finish(ToGrpcStatus(failed_));
      return;
    }
    if (!reads_done_ || reading_ || !waiting_.empty() || OutstandingLocked() > 0) return;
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
      StartWrite(&stats_message_);
      return;
    }
    finished_ = true;
    Finish(grpc::Status::OK);
  }

  DepthServiceImpl* const service_;
  grpc::CallbackServerContext* const context_;
  absl::Mutex mu_;
  StereoRequest request_ ABSL_GUARDED_BY(mu_);
  depth::v1::StereoOptions stream_options_ ABSL_GUARDED_BY(mu_);
  depth::v1::FramePolicy policy_ ABSL_GUARDED_BY(mu_) = depth::v1::FRAME_POLICY_ALL;
  cv::Size frame_size_ ABSL_GUARDED_BY(mu_);
  uint64_t frames_read_ ABSL_GUARDED_BY(mu_) = 0;
  uint64_t next_write_ ABSL_GUARDED_BY(mu_) = 0;
  uint64_t frames_computed_ ABSL_GUARDED_BY(mu_) = 0;
  uint64_t frames_dropped_ ABSL_GUARDED_BY(mu_) = 0;
  int jobs_in_pipeline_ ABSL_GUARDED_BY(mu_) = 0;
  // Frames read but not yet submitted (LATEST keeps at most one).
  std::deque<Frame> waiting_ ABSL_GUARDED_BY(mu_);
  // Warm start: the last computed frame's engine state and thumbnail.
  cv::Mat last_disparity_low_ ABSL_GUARDED_BY(mu_);
  cv::Mat last_thumbnail_ ABSL_GUARDED_BY(mu_);
  std::map<uint64_t, StereoResponse> pending_ ABSL_GUARDED_BY(mu_);
  depth::v1::Timings timing_sum_ ABSL_GUARDED_BY(mu_);
  StereoResponse stats_message_ ABSL_GUARDED_BY(mu_);
  bool reading_ ABSL_GUARDED_BY(mu_) = false;
  bool reads_done_ ABSL_GUARDED_BY(mu_) = false;
  bool writing_ ABSL_GUARDED_BY(mu_) = false;
  bool stats_written_pending_ ABSL_GUARDED_BY(mu_) = false;
  bool finished_ ABSL_GUARDED_BY(mu_) = false;
  absl::Status failed_ ABSL_GUARDED_BY(mu_);
};

grpc::ServerBidiReactor<StereoRequest, StereoResponse>* DepthServiceImpl::StreamStereo(
    grpc::CallbackServerContext* context) {
  return new StreamReactor(this, context);
}

}  // namespace depth::server
