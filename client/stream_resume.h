// The bookkeeping that lets one StereoStream outlive the StreamStereo calls
// under it: when a call ends because its server or the connection went away,
// the stream opens a new call (another replica under round robin, or the same
// one once it is back) and re-sends what the lost one had not answered. Free
// of gRPC and of time: the caller passes `now` and does the waiting, so the
// tests need neither a server nor sleeps.
//
// Frames are numbered in write order for the whole stream (the caller's frame
// indices); each call's server numbers its own frames from 0, and Answered
// maps them back. ALL re-sends every unanswered frame; LATEST re-sends the
// newest and answers the others as dropped. Each frame is answered once, and
// an answered frame is never re-sent. A call's first message carries the
// stream's calibration and stream-wide settings (the server takes them from
// it), so a resumed call starts as the first did, with a cold warm start.
//
// Resuming gives up `reconnect_timeout` after the call was lost (an answer on
// a resumed call ends the outage), waiting between tries with exponential
// backoff and jitter. Statuses the request caused (INVALID_ARGUMENT,
// RESOURCE_EXHAUSTED, UNAUTHENTICATED, ...) and the caller's own cancellation
// are never resumed.
//
// Not thread-safe: StereoStream calls it under its own lock.
#ifndef DEPTH_CLIENT_STREAM_RESUME_H_
#define DEPTH_CLIENT_STREAM_RESUME_H_

#include <cstdint>
#include <deque>
#include <functional>
#include <optional>
#include <vector>

#include "absl/random/random.h"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "depth/v1/depth_service.pb.h"

namespace depth::client {

struct ResumeOptions {
  // How long after losing its call a stream keeps trying to resume before it
  // fails with the last status; zero = never resume.
  absl::Duration reconnect_timeout = absl::Seconds(30);
  // Wait before the first try; each further wait is `backoff_multiplier`
  // times longer, up to `max_backoff`.
  absl::Duration initial_backoff = absl::Milliseconds(100);
  absl::Duration max_backoff = absl::Seconds(2);
  double backoff_multiplier = 2.0;
  // Each wait is drawn uniformly from [1 - jitter, 1 + jitter] times the
  // backoff, so that clients of one lost replica do not return in step.
  double jitter = 0.2;
  // Draws uniformly from [0, 1); null = absl::BitGen. Tests fix it.
  std::function<double()> random_unit;
};

class StreamResume {
 public:
  // INVALID_ARGUMENT naming the field for a negative duration, a multiplier
  // below 1 or a jitter outside [0, 1].
  static absl::StatusOr<StreamResume> Create(ResumeOptions options);

  // A status that says the server or the connection went away: UNAVAILABLE,
  // CANCELLED that the caller did not ask for (a server shutting down), and
  // the transport's reset streams (INTERNAL / UNKNOWN "RST_STREAM", "Stream
  // removed").
  static bool IsServerLoss(const absl::Status& status, bool cancelled_by_caller);

  // The caller's next frame, as StereoStream built it. Returns the message
  // to write on the current call, or nullopt while there is none (the frame
  // goes with the next Resume).
  std::optional<v1::StereoRequest> Sent(v1::StereoRequest request);

  // The current call's next response (not the stats message), renumbered as
  // the caller's frame. INTERNAL when the server answers a frame out of
  // order or one it was not sent.
  absl::StatusOr<v1::StereoResponse> Answered(v1::StereoResponse response);

  // The current call ended with `status` (not OK) at `now`, the stream not
  // complete. resume: wait `wait`, open a new call and Resume(); otherwise
  // the stream fails with `status` (after a give-up, saying so).
  struct Verdict {
    bool resume = false;
    absl::Duration wait;
    absl::Status status;
  };
  Verdict Lost(const absl::Status& status, bool cancelled_by_caller, absl::Time now);

  // A new call is open: what to write on it, in order, and the answers the
  // caller gets at once, before any answer of the new call (LATEST drops).
  struct Resumption {
    std::vector<v1::StereoRequest> resend;
    std::vector<v1::StereoResponse> dropped;
  };
  Resumption Resume();

  // The server's closing statistics, made the whole stream's after a resume
  // (frames and dropped count every call's; mean timings are the last
  // server's).
  v1::StreamStats StreamStats(v1::StreamStats last_server) const;

  int reconnects() const { return reconnects_; }
  // Frames written at least once and not answered yet.
  size_t unanswered() const { return unanswered_.size(); }
  // Frames written again on a resumed call, over the whole stream.
  int64_t frames_resent() const { return frames_resent_; }

 private:
  explicit StreamResume(ResumeOptions options) : options_(std::move(options)) {}

  struct SentFrame {
    uint64_t index = 0;
    v1::StereoRequest request;
    bool written = false;  // on some call already
  };
  // `request` as the first message of a call: the stream's calibration and
  // stream-wide settings.
  v1::StereoRequest FirstOfCall(v1::StereoRequest request) const;
  double RandomUnit();

  ResumeOptions options_;
  absl::BitGen bitgen_;
  // The first frame's settings, which each call's first message repeats.
  std::optional<v1::StereoOptions> stream_options_;
  std::optional<v1::StereoCalibration> calibration_;
  uint64_t frames_sent_ = 0;
  uint64_t frames_dropped_ = 0;  // answered as dropped, by a server or here
  // Oldest first; answers come in this order.
  std::deque<SentFrame> unanswered_;
  // The current call: whether it is open, how many messages went on it, and
  // how many of them it answered.
  bool call_open_ = true;
  uint64_t call_sent_ = 0;
  uint64_t call_answered_ = 0;
  // When the current outage began; unset while the stream is healthy.
  std::optional<absl::Time> outage_start_;
  absl::Duration backoff_;
  int reconnects_ = 0;
  int64_t frames_resent_ = 0;
};

}  // namespace depth::client

#endif  // DEPTH_CLIENT_STREAM_RESUME_H_
