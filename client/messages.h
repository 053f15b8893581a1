// What callers give and get per call, and its conversion to / from the wire.
#ifndef DEPTH_CLIENT_MESSAGES_H_
#define DEPTH_CLIENT_MESSAGES_H_

#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "absl/status/statusor.h"
#include "depth/v1/depth_service.pb.h"

namespace depth::client {

// One rectified stereo pair. Images come from wire::EncodeImage (raw pixels of a
// cv::Mat) or ReadEncodedImage (a PNG/JPEG file's bytes).
struct StereoFrame {
  v1::Image left;
  v1::Image right;
  // Optional client monocular maps (CV_32FC1, relative inverse depth in
  // [0, 1], image size): both or none. They replace the server's VFM.
  cv::Mat mono_left;
  cv::Mat mono_right;
  // Echoed in the response; "" is allowed.
  std::string tag;
  // Streams only: forget the temporal state before this frame.
  bool reset_temporal_state = false;
};

// Mirrors v1::StereoOptions.
struct StereoCallOptions {
  // Maps to return; empty = disparity and confidence (and depth when
  // focal_baseline > 0).
  std::vector<v1::Output> outputs;
  // Refinement iterations of the neural engine; 0 = server default.
  uint32_t iterations = 0;
  v1::MapEncoding encoding = v1::MAP_ENCODING_FLOAT32;
  // PNG16 scale (stored = value x scale); 0 = 256.
  float png16_scale = 0;
  // Focal length in pixels x baseline in metres; > 0 enables OUTPUT_DEPTH.
  double focal_baseline = 0;
  // Latency budget in ms; 0 = only the deadline bounds the call.
  uint32_t latency_budget_ms = 0;
  // Streams only.
  v1::FramePolicy frame_policy = v1::FRAME_POLICY_ALL;
  bool warm_start = false;
  // Iterations of warm-started frames; 0 = `iterations`.
  uint32_t warm_start_iterations = 0;
};

// Every map decoded to CV_32FC1; a map the server did not return is empty.
struct StereoResult {
  cv::Mat disparity;
  cv::Mat confidence;
  cv::Mat scaled_mono_left;
  cv::Mat scaled_mono_right;
  cv::Mat mono_left;
  cv::Mat mono_right;
  cv::Mat depth;
  // The response as received (tag, timings, models, stream fields, payloads).
  v1::StereoResponse response;
};

struct MonoResult {
  // Relative inverse depth in [0, 1], CV_32FC1.
  cv::Mat mono;
  v1::MonoResponse response;
};

// Both views as raw pixels (wire::EncodeImage), e.g. frames of a video.
absl::StatusOr<StereoFrame> StereoFrameFromMats(const cv::Mat& left, const cv::Mat& right);
// Both views as their files' encoded bytes (ReadEncodedImage).
absl::StatusOr<StereoFrame> StereoFrameFromFiles(const std::string& left_path,
                                                 const std::string& right_path);

// All outputs; what `depthctl stereo` asks for.
std::vector<v1::Output> AllStereoOutputs();

// INVALID_ARGUMENT when only one mono map is given or one is not CV_32FC1.
absl::StatusOr<v1::StereoRequest> MakeStereoRequest(const StereoFrame& frame,
                                                    const StereoCallOptions& options);

// DATA_LOSS when a map payload is malformed.
absl::StatusOr<StereoResult> DecodeStereoResponse(v1::StereoResponse response);
absl::StatusOr<MonoResult> DecodeMonoResponse(v1::MonoResponse response);

}  // namespace depth::client

#endif  // DEPTH_CLIENT_MESSAGES_H_
