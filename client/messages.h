// What callers give and get per call, and its conversion to / from the wire.
#ifndef DEPTH_CLIENT_MESSAGES_H_
#define DEPTH_CLIENT_MESSAGES_H_

#include <optional>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "absl/status/statusor.h"
#include "depth/v1/depth_service.pb.h"

namespace depth::client {

// One stereo pair: rectified, or raw with StereoCallOptions::calibration.
// Images come from wire::EncodeImage (raw pixels of a cv::Mat) or
// ReadEncodedImage (a PNG/JPEG file's bytes).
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

// What a stereo call asks for: the wire's options, sent as they are, and the
// cameras, which the request carries beside them.
struct StereoCallOptions {
  // Unset fields mean what the proto says: no outputs = disparity and
  // confidence (and depth with focal_baseline), encoding float32, 0 = the
  // server's default.
  v1::StereoOptions stereo;
  // The cameras (calibration_files.h reads them from files): the server
  // rectifies raw pairs (unless `rectified`) and answers depth and points in
  // the unit of the translation. Streams: the first frame's holds throughout.
  std::optional<v1::StereoCalibration> calibration;
  // The server's model repository model to answer with; "" = its default.
  // Streams: every frame carries it.
  std::string model;
};

// Every map decoded to CV_32FC1 (point_cloud CV_32FC3: X, Y, Z); a map the
// server did not return is empty.
struct StereoResult {
  cv::Mat disparity;
  // The model's mono-guidance confidence (SGBM: its own).
  cv::Mat confidence;
  cv::Mat scaled_mono_left;
  cv::Mat scaled_mono_right;
  cv::Mat mono_left;
  cv::Mat mono_right;
  // In the calibration's length unit (metres with focal_baseline).
  cv::Mat depth;
  // In the rectified left camera's frame; NaN where the disparity is invalid.
  cv::Mat point_cloud;
  cv::Mat disparity_right;
  // Left-right consistency of the final disparities, in [0, 1].
  cv::Mat stereo_confidence;
  // What the server did to raw images (set when a calibration was sent);
  // every map is in its frame.
  std::optional<v1::Rectification> rectification;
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

// The image and mono outputs; what `depthctl stereo` asks for by default.
std::vector<v1::Output> AllStereoOutputs();

// The lower-case output name without its prefix ("disparity_right" for
// OUTPUT_DISPARITY_RIGHT), as depthctl --outputs and the file names use it.
std::string OutputName(v1::Output output);
// Comma-separated output names, e.g. "disparity,depth,point_cloud".
// INVALID_ARGUMENT naming an unknown or repeated name and listing the known.
absl::StatusOr<std::vector<v1::Output>> ParseOutputNames(const std::string& names);

// Replaces the outputs `options` asks for.
void SetOutputs(const std::vector<v1::Output>& outputs, v1::StereoOptions* options);

// INVALID_ARGUMENT when only one mono map is given or one is not CV_32FC1.
absl::StatusOr<v1::StereoRequest> MakeStereoRequest(const StereoFrame& frame,
                                                    const StereoCallOptions& options);

// DATA_LOSS when a map payload is malformed.
absl::StatusOr<StereoResult> DecodeStereoResponse(v1::StereoResponse response);
absl::StatusOr<MonoResult> DecodeMonoResponse(v1::MonoResponse response);

}  // namespace depth::client

#endif  // DEPTH_CLIENT_MESSAGES_H_
