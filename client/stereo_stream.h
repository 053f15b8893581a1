// One StreamStereo call: frames written in order, responses read in order.
#ifndef DEPTH_CLIENT_STEREO_STREAM_H_
#define DEPTH_CLIENT_STEREO_STREAM_H_

#include <condition_variable>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include <grpcpp/client_context.h>
#include <grpcpp/support/sync_stream.h>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "client/messages.h"
#include "depth/v1/depth_service.grpc.pb.h"

namespace depth::client {

struct StreamOptions {
  // Frames written but not yet Read; Write blocks while this many are out.
  int window = 4;
};

// Created by DepthClient::OpenStream. One thread may Write (then WritesDone)
// while another Reads; Finish comes last, after Read reported the end.
// Single-threaded callers Read whenever InFlight() reaches the window, since
// Write would otherwise block forever. The server answers every frame,
// possibly with `dropped` set and no maps (FRAME_POLICY_LATEST).
class StereoStream {
 public:
  StereoStream(std::unique_ptr<grpc::ClientContext> context,
               std::unique_ptr<grpc::ClientReaderWriter<v1::StereoRequest, v1::StereoResponse>> stream,
               std::string target, const StreamOptions& options);
  // Cancels the call if Finish was not called.
  ~StereoStream();

  // Blocks while the window is full. The first frame's calibration holds for
  // the whole stream and is sent once; later frames may repeat it or give
  // none. INVALID_ARGUMENT for a bad frame or a changed calibration,
  // FAILED_PRECONDITION after WritesDone, ABORTED when the call has ended
  // (Finish gives the server's status).
  absl::Status Write(const StereoFrame& frame, const StereoCallOptions& options = {});

  // Blocks for the answer to the next frame in write order; nullopt once the
  // server has answered everything after WritesDone, or the call failed (see
  // Finish). The server's closing statistics go to stats(), not to Read.
  absl::StatusOr<std::optional<StereoResult>> Read();

  // The server's closing statistics, once Read returned nullopt after a
  // complete stream.
  const std::optional<v1::StreamStats>& stats() const { return stats_; }

  // Half-closes: no more frames. FAILED_PRECONDITION when called twice.
  absl::Status WritesDone();

  // The call's final status (server address named in errors). Blocks until
  // the server closes the call.
  absl::Status Finish();

  // Ends the call from any thread: blocked Write and Read return, Finish
  // gives CANCELLED.
  void Cancel();

  int InFlight() const;
  int window() const { return window_; }

 private:
  std::unique_ptr<grpc::ClientContext> context_;
  std::unique_ptr<grpc::ClientReaderWriter<v1::StereoRequest, v1::StereoResponse>> stream_;
  const std::string target_;
  const int window_;

  mutable std::mutex mu_;
  std::condition_variable room_;
  int in_flight_ = 0;        // Guarded by mu_.
  bool ended_ = false;       // Read saw the end; guarded by mu_.
  bool writes_done_ = false; // Guarded by mu_.
  bool finished_ = false;
  std::optional<v1::StreamStats> stats_;  // Only the reader thread touches it.
  // Only the writer thread touches these.
  bool wrote_first_frame_ = false;
  std::optional<v1::StereoCalibration> stream_calibration_;
};

}  // namespace depth::client

#endif  // DEPTH_CLIENT_STEREO_STREAM_H_
