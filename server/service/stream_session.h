// The logic of one StreamStereo call, free of gRPC so that it is tested on its
// own: the read window, the ALL and LATEST frame policies, frame order, the
// calibration a stream keeps, and the stream's statistics. Each frame goes
// through calls.h like a unary call; warm start is warm_start.h's. The
// reactor (depth_service.cc) only moves messages between gRPC and the
// session through StreamSink.
//
// Frames are read while fewer than `stream_window` are outstanding (read, not
// yet answered), so a slow client bounds server memory. Each read frame is
// decoded on the executor, never on the caller's thread, one frame of a
// stream at a time so that frames keep their order; a full executor ends the
// stream with UNAVAILABLE naming the frame. ALL submits every frame at once
// (VFM of frame k+1 runs while stereo computes frame k); LATEST keeps one
// frame computing and at most one waiting, answering a replaced waiting
// frame as dropped. With warm start a frame refines from its predecessor's
// state, so frames are computed one after the other. Responses are written
// one at a time in frame order; after the client half-closes and every frame
// is answered, one last message carries the stats. Errors end the stream with
// a status naming the frame; so does a frame beyond the caller's
// --max_inflight_per_client (RESOURCE_EXHAUSTED).
//
// Drain (the server shutting down) hands the stream over to another replica:
// no more frames are read, the frames already read are computed and
// answered, then the stream ends with UNAVAILABLE "server draining", which
// the client resumes elsewhere re-sending what was not answered (a stream
// the client had half-closed ends as usual, with its stats and OK).
//
// Thread-safety: every method may be called from any thread. The session's
// lock guards bookkeeping only: decoding, submitting and completing a frame
// run outside it. The sink is called with the lock held and must not block
// or call back. Finish is called exactly once, once nothing of the stream is
// left in the executor or the pipeline, after which no sink method is
// called; the session may then be destroyed (the destructor waits for a
// caller still inside the session to leave).
#ifndef DEPTH_SERVER_SERVICE_STREAM_SESSION_H_
#define DEPTH_SERVER_SERVICE_STREAM_SESSION_H_

#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "absl/base/thread_annotations.h"
#include "absl/status/status.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "depth/v1/depth_service.pb.h"
#include "server/service/calls.h"
#include "server/service/inflight_limiter.h"
#include "server/service/service_observer.h"
#include "server/service/warm_start.h"

namespace depth::server {

// What a session does to its call.
class StreamSink {
 public:
  virtual ~StreamSink() = default;
  // Reads the next message into `request` (OnReadDone follows).
  virtual void StartRead(depth::v1::StereoRequest* request) = 0;
  // Writes `response`, which stays alive until OnWriteDone.
  virtual void StartWrite(const depth::v1::StereoResponse* response) = 0;
  virtual void Finish(const absl::Status& status) = 0;
};

// The service's parts a session uses; all outlive the session.
struct StreamEnvironment {
  CallEnvironment call;
  // Frames read but not yet answered (ServiceOptions::stream_window).
  uint32_t stream_window = 0;
  // Counts each read frame until it is answered; null: no limit.
  InflightLimiter* limiter = nullptr;
  // Told of each dropped frame; may be null.
  ServiceObserver* observer = nullptr;
};

class StreamSession {
 public:
  // `call`'s deadline bounds every frame (with each frame's latency budget);
  // its caller and flow are every frame's.
  StreamSession(const StreamEnvironment& environment, StreamSink* sink, CallStart call);
  ~StreamSession();

  // Starts reading, or finishes at once with `accepting` when it is an error.
  void Start(const absl::Status& accepting);
  void OnReadDone(bool ok);
  void OnWriteDone(bool ok);
  void OnCancel();
  // Idempotent; before Start, the stream ends there without reading.
  void Drain();
  // Ends the stream with `status` when every frame read has been answered
  // and nothing has been read or written since `since`: the client has sent
  // nothing and waits for nothing (the service's idle-stream limit). Returns
  // whether it did.
  bool EndIfIdleSince(absl::Time since, const absl::Status& status);

 private:
  struct Frame {
    uint64_t index = 0;
    std::string tag;
    int priority = 0;  // as requested (metric label)
    DecodedStereo decoded;
    // The model version answering it (resolved when it was decoded).
    CallEnvironment env;
    // Warm start only: the left view's thumbnail and the scale it runs at.
    cv::Mat thumbnail;
    float inference_scale = 1;
    bool reset_temporal_state = false;
    bool warm_started = false;
    // Filled on the executor when the frame is computed.
    depth::v1::StereoResponse response;
  };
  struct ReadFrame {
    uint64_t index = 0;
    absl::Time start;
    depth::v1::StereoRequest request;
  };
  // Frames taken off the lock's bookkeeping to submit once it is released.
  using ToSubmit = std::vector<std::shared_ptr<Frame>>;

  size_t OutstandingLocked() const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void StartReadLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void MaybeReadLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void MaybeDecodeLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void Decode(ReadFrame read);
  void AcceptFrameLocked(Frame frame, ToSubmit& to_submit) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // Applies warm start and counts the frame in the pipeline.
  std::shared_ptr<Frame> StartFrameLocked(Frame frame) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // Without the lock: submits each frame, failing the stream on a refusal.
  void Submit(ToSubmit frames) ABSL_LOCKS_EXCLUDED(mu_);
  void OnFrameComputed(const std::shared_ptr<Frame>& frame, absl::Status status,
                       ComputedState state) ABSL_LOCKS_EXCLUDED(mu_);
  void AnswerDroppedLocked(const Frame& frame) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void WriteNextLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void FailLocked(absl::Status status) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void MaybeFinishLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  bool Failed() ABSL_LOCKS_EXCLUDED(mu_);

  const StreamEnvironment env_;
  StreamSink* const sink_;
  const CallStart call_;
  absl::Mutex mu_;
  depth::v1::StereoRequest request_ ABSL_GUARDED_BY(mu_);
  // The first message's settings, which hold for the whole stream (a frame
  // naming a model overrides stream_model_ for itself).
  std::string stream_model_ ABSL_GUARDED_BY(mu_);
  depth::v1::StereoOptions stream_options_ ABSL_GUARDED_BY(mu_);
  depth::v1::StereoCalibration stream_calibration_ ABSL_GUARDED_BY(mu_);
  bool has_calibration_ ABSL_GUARDED_BY(mu_) = false;
  depth::v1::FramePolicy policy_ ABSL_GUARDED_BY(mu_) = depth::v1::FRAME_POLICY_ALL;
  cv::Size frame_size_ ABSL_GUARDED_BY(mu_);
  uint64_t frames_read_ ABSL_GUARDED_BY(mu_) = 0;
  uint64_t next_write_ ABSL_GUARDED_BY(mu_) = 0;
  uint64_t frames_computed_ ABSL_GUARDED_BY(mu_) = 0;
  uint64_t frames_dropped_ ABSL_GUARDED_BY(mu_) = 0;
  int jobs_in_pipeline_ ABSL_GUARDED_BY(mu_) = 0;
  // Read frames waiting for the executor, and whether one is being decoded.
  std::deque<ReadFrame> to_decode_ ABSL_GUARDED_BY(mu_);
  bool decoding_ ABSL_GUARDED_BY(mu_) = false;
  // Decoded frames not yet submitted (LATEST keeps at most one).
  std::deque<Frame> waiting_ ABSL_GUARDED_BY(mu_);
  WarmStart warm_start_ ABSL_GUARDED_BY(mu_);
  // "name@version" of the model that computed the warm-start state.
  std::string warm_model_ ABSL_GUARDED_BY(mu_);
  std::map<uint64_t, depth::v1::StereoResponse> pending_ ABSL_GUARDED_BY(mu_);
  // The limiter's hold on each frame read and not yet answered.
  std::map<uint64_t, InflightLimiter::Slot> in_flight_ ABSL_GUARDED_BY(mu_);
  depth::v1::Timings timing_sum_ ABSL_GUARDED_BY(mu_);
  depth::v1::StereoResponse stats_message_ ABSL_GUARDED_BY(mu_);
  bool reading_ ABSL_GUARDED_BY(mu_) = false;
  bool reads_done_ ABSL_GUARDED_BY(mu_) = false;
  bool writing_ ABSL_GUARDED_BY(mu_) = false;
  bool stats_written_pending_ ABSL_GUARDED_BY(mu_) = false;
  bool finished_ ABSL_GUARDED_BY(mu_) = false;
  bool draining_ ABSL_GUARDED_BY(mu_) = false;
  absl::Status failed_ ABSL_GUARDED_BY(mu_);
  // The last read or write done (or the start).
  absl::Time last_activity_ ABSL_GUARDED_BY(mu_);
};

}  // namespace depth::server

#endif  // DEPTH_SERVER_SERVICE_STREAM_SESSION_H_
