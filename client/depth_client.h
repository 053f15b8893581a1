// Synchronous and asynchronous calls to a remote DepthService.
#ifndef DEPTH_CLIENT_DEPTH_CLIENT_H_
#define DEPTH_CLIENT_DEPTH_CLIENT_H_

#include <functional>
#include <future>
#include <memory>
#include <string>
#include <thread>

#include <grpcpp/channel.h>
#include <grpcpp/client_context.h>
#include <grpcpp/completion_queue.h>
#include <opencv2/core/mat.hpp>

#include "absl/status/statusor.h"
#include "client/client_options.h"
#include "client/messages.h"
#include "client/stereo_stream.h"
#include "depth/v1/depth_service.grpc.pb.h"
#include "grpc/health/v1/health.grpc.pb.h"

namespace depth::client {

struct MonoCallOptions {
  v1::MapEncoding encoding = v1::MAP_ENCODING_FLOAT32;
  // PNG16 scale; 0 = 256.
  float png16_scale = 0;
  // Scheduling class (server README: flows, classes and limits).
  v1::Priority priority = v1::PRIORITY_UNSPECIFIED;
  std::string tag;
  // The server's model repository model to answer with; "" = its default.
  std::string model;
};

// Thread-safe; calls may run concurrently from any thread. Every call blocks
// until its response arrives or the deadline (options.deadline_ms) passes,
// except the *Async forms. Errors carry the gRPC code (UNAVAILABLE when the
// server cannot be reached, DEADLINE_EXCEEDED, the server's INVALID_ARGUMENT,
// RESOURCE_EXHAUSTED...) and a message naming the server address, or the
// local conversion errors of proto/wire / messages.h.
class DepthClient {
 public:
  using StereoCallback = std::function<void(absl::StatusOr<StereoResult>)>;

  // Does not connect: an unreachable server shows on the first call.
  static absl::StatusOr<std::unique_ptr<DepthClient>> Create(const ClientOptions& options);

  // Waits for the asynchronous calls still running and their callbacks.
  ~DepthClient();

  absl::StatusOr<StereoResult> EstimateStereo(const StereoFrame& frame,
                                              const StereoCallOptions& options = {});
  // Sends the images as raw pixels (wire::EncodeImage), without mono maps.
  absl::StatusOr<StereoResult> EstimateStereo(const cv::Mat& left, const cv::Mat& right,
                                              const StereoCallOptions& options = {});

  // Returns at once; `done` runs once with the result, on this client's
  // completion thread: it may start new calls but must not block for long
  // (it holds up the other completions).
  void EstimateStereoAsync(const StereoFrame& frame, const StereoCallOptions& options,
                           StereoCallback done);
  std::future<absl::StatusOr<StereoResult>> EstimateStereoAsync(
      const StereoFrame& frame, const StereoCallOptions& options = {});

  absl::StatusOr<MonoResult> EstimateMono(const v1::Image& image,
                                          const MonoCallOptions& options = {});
  absl::StatusOr<MonoResult> EstimateMono(const cv::Mat& image,
                                          const MonoCallOptions& options = {});

  absl::StatusOr<v1::ServerInfo> GetServerInfo();

  // grpc.health.v1 Check of `service` ("" = the whole server).
  absl::StatusOr<grpc::health::v1::HealthCheckResponse::ServingStatus> Health(
      const std::string& service = "");

  // Opens a StreamStereo call (not bounded by deadline_ms). The stream must
  // not outlive this client.
  absl::StatusOr<std::unique_ptr<StereoStream>> OpenStream(const StreamOptions& options = {});

  const std::string& target() const { return options_.target; }

 private:
  DepthClient(ClientOptions options, std::shared_ptr<grpc::Channel> channel);

  // Body of completion_thread_: runs each finished call's callback.
  void RunCompletions();

  // A context carrying the bearer token and, if `bounded`, the call deadline.
  std::unique_ptr<grpc::ClientContext> NewContext(bool bounded) const;

  ClientOptions options_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::DepthService::Stub> stub_;
  std::unique_ptr<grpc::health::v1::Health::Stub> health_stub_;

  // Completions of the asynchronous calls, run by completion_thread_.
  grpc::CompletionQueue completions_;
  std::thread completion_thread_;
};

}  // namespace depth::client

#endif  // DEPTH_CLIENT_DEPTH_CLIENT_H_
