// One stereo stream: frames written in order, responses read in order, over
// StreamStereo calls that are resumed when their server goes away
// (stream_resume.h).
#ifndef DEPTH_CLIENT_STEREO_STREAM_H_
#define DEPTH_CLIENT_STEREO_STREAM_H_

#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "client/messages.h"
#include "client/stream_resume.h"
#include "depth/v1/depth_service.pb.h"

namespace depth::client {

// What a stream tells of each resume.
struct ResumeEvent {
  // The status that ended the lost call.
  absl::Status lost;
  // 1 for the stream's first resume.
  int reconnect = 0;
  // Unanswered frames written again on the new call, and (LATEST) answered
  // as dropped instead.
  size_t resent = 0;
  size_t dropped = 0;
  // From the loss to the new call's frames written.
  absl::Duration took;
};

struct StreamOptions {
  // Frames written but not yet Read; Write blocks while this many are out.
  int window = 4;
  // Called after each resume, on a thread of the stream's; it must not call
  // back into the stream.
  std::function<void(const ResumeEvent&)> on_resume;
};

// One StreamStereo call under a StereoStream: gRPC's (DepthClient) or a
// test's fake. Write, WritesDone and Finish are never called concurrently
// with each other; Read runs beside them; Cancel may come from any thread.
class StreamCall {
 public:
  virtual ~StreamCall() = default;
  // false once the call has ended.
  virtual bool Write(const v1::StereoRequest& request) = 0;
  virtual void WritesDone() = 0;
  // false at the end of the call's responses.
  virtual bool Read(v1::StereoResponse* response) = 0;
  // The call's status (server address named in errors), once Read returned
  // false. Called once.
  virtual absl::Status Finish() = 0;
  virtual void Cancel() = 0;
};
using StreamCallOpener = std::function<std::unique_ptr<StreamCall>()>;

// Created by DepthClient::OpenStream. One thread may Write (then WritesDone)
// while another Reads; Finish comes last, after Read reported the end.
// Single-threaded callers Read whenever InFlight() reaches the window, since
// Write would otherwise block forever. The server answers every frame,
// possibly with `dropped` set and no maps (FRAME_POLICY_LATEST).
//
// When a call ends because its server or the connection went away, Read
// resumes the stream on a new call (ResumeOptions: backoff, give-up time),
// re-sending the frames not answered yet, so that the caller sees each frame
// answered once, in order, with its own frame index; Read blocks meanwhile.
// After a resume warm start begins cold again (`warm_started` false).
class StereoStream {
 public:
  // `open` makes each call, the first one now; `resume` has been validated
  // (StreamResume::Create).
  StereoStream(StreamCallOpener open, StreamResume resume, const StreamOptions& options);
  // Cancels the call if Finish was not called.
  ~StereoStream();

  // Blocks while the window is full. The first frame's calibration holds for
  // the whole stream and is sent once; later frames may repeat it or give
  // none. INVALID_ARGUMENT for a bad frame or a changed calibration,
  // FAILED_PRECONDITION after WritesDone, ABORTED when the stream has ended
  // (Finish gives why).
  absl::Status Write(const StereoFrame& frame, const StereoCallOptions& options = {});

  // Blocks for the answer to the next frame in write order; nullopt once the
  // server has answered everything after WritesDone, or the stream failed
  // (see Finish). The server's closing statistics go to stats(), not to Read.
  absl::StatusOr<std::optional<StereoResult>> Read();

  // The closing statistics (the whole stream's after resumes), once Read
  // returned nullopt after a complete stream.
  const std::optional<v1::StreamStats>& stats() const { return stats_; }

  // Half-closes: no more frames. FAILED_PRECONDITION when called twice.
  absl::Status WritesDone();

  // The stream's final status: the last call's (server address named in
  // errors); a stream that gave up resuming says so. Blocks until the server
  // closes the call when Read has not seen the end.
  absl::Status Finish();

  // Ends the stream from any thread: blocked Write and Read return, Finish
  // gives CANCELLED; no resume follows.
  void Cancel();

  int InFlight() const;
  int window() const { return window_; }
  // Resumes so far.
  int reconnects() const;

 private:
  // Read's part once the current call's responses ended: OK to read on (a
  // new call), or the stream's end (ended_ is then set).
  bool ResumeAfterEnd();
  // On resender_: opens the new call, then re-sends the unanswered frames.
  void OpenAndResend(const absl::Status& lost, absl::Time lost_at);
  void EndLocked(absl::Status status);

  const StreamCallOpener open_;
  const int window_;
  const std::function<void(const ResumeEvent&)> on_resume_;

  // Held by whoever writes on the current call or replaces it; taken before mu_.
  std::mutex write_mu_;
  mutable std::mutex mu_;
  std::condition_variable room_;       // in_flight_ dropped, or ended_/cancelled_
  std::condition_variable cancelled_cv_;
  std::condition_variable installed_;  // call_generation_ moved on
  StreamResume resume_;                // Guarded by mu_.
  // The current call; null between a lost call and its successor. Replaced
  // under both locks.
  std::shared_ptr<StreamCall> call_;
  uint64_t call_generation_ = 0;  // Calls opened by resumes; guarded by mu_.
  std::thread resender_;          // The last resume's; only the reader starts it.
  // Answers the caller gets before reading on (LATEST drops at a resume).
  std::deque<v1::StereoResponse> ready_;  // Guarded by mu_.
  int in_flight_ = 0;        // Guarded by mu_.
  bool ended_ = false;       // Read saw the end; guarded by mu_.
  absl::Status final_;       // Once ended_; guarded by mu_.
  bool writes_done_ = false; // Guarded by mu_.
  bool cancelled_ = false;   // Guarded by mu_.
  bool finished_ = false;
  std::optional<v1::StreamStats> stats_;  // Only the reader thread touches it.
  // Only the writer thread touches these.
  bool wrote_first_frame_ = false;
  std::optional<v1::StereoCalibration> stream_calibration_;
};

}  // namespace depth::client

#endif  // DEPTH_CLIENT_STEREO_STREAM_H_
