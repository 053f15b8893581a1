// Converting between API messages and pipeline jobs: validating and decoding a
// StereoRequest / MonoRequest (rectifying raw calibrated views), and building
// the response from a job result (metric maps, confidence masking). Shared by
// the unary and streaming calls. Errors are INVALID_ARGUMENT naming the
// offending field. PrepareStereo blocks for the decoding and remapping (and,
// on a rectification cache miss, building the tables: ~7 ms at 640x480):
// call it off the gRPC reaction threads.
#ifndef DEPTH_SERVER_CODEC_STEREO_REQUEST_H_
#define DEPTH_SERVER_CODEC_STEREO_REQUEST_H_

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>

#include <opencv2/core/mat.hpp>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "depth/v1/depth_service.pb.h"
#include "model/stereoanywhere/config.h"
#include "server/scheduling/depth_pipeline.h"
#include "server/codec/calibration.h"
#include "proto/wire/depth_from_disparity.h"
#include "server/codec/image_decoding.h"
#include "server/codec/rectifier.h"

namespace depth::server {

struct RequestLimits {
  ImageLimits image;
  // Used when a request leaves iterations at 0.
  uint32_t default_iterations = 32;
  // Fewest iterations a latency budget may cut a request to.
  uint32_t min_iterations = 4;
  uint32_t max_iterations = 256;
  // Largest response the transport will send (its max message size); a
  // request whose raw-encoded maps cannot fit is refused before any compute.
  // 0: no limit.
  int64_t max_response_bytes = 0;
  // Remap tables shared by every request; null: built per request (tests).
  std::shared_ptr<Rectifier> rectifier;
  // Used when a request leaves options.vol_downsample unset (--vol_downsample).
  uint32_t default_vol_downsample = 0;
  // Largest vol_downsample the network supports.
  uint32_t max_vol_downsample = uint32_t(model::kMaxVolDownsample);
};

// options.focal_baseline given with a calibration must agree with the
// calibration's rectified f * |T| within this fraction.
inline constexpr double kFocalBaselineAgreement = 0.02;

// Which maps to return and how.
struct ResponsePlan {
  bool disparity = false;
  bool confidence = false;
  bool scaled_mono_left = false;
  bool scaled_mono_right = false;
  bool mono_left = false;
  bool mono_right = false;
  bool depth = false;
  bool point_cloud = false;
  bool disparity_right = false;
  bool stereo_confidence = false;
  depth::v1::MapEncoding encoding = depth::v1::MAP_ENCODING_FLOAT32;
  float png16_scale = 0;
  double focal_baseline = 0;
  // Pixels whose stereo confidence is below it are invalid in the disparity,
  // depth and point cloud; 0 = off.
  float min_confidence = 0;
  // Set by PrepareStereo: from the calibration, else from focal_baseline
  // alone (no intrinsics: no point cloud).
  std::optional<wire::DisparityGeometry> geometry;
  // Set by PrepareStereo when the request has a calibration.
  std::optional<RectifiedGeometry> rectification;

  // Maps the response will hold (a point cloud counts three).
  int MapCount() const;
  // The engine must compute the right view (and the stereo confidence).
  bool NeedsRightView() const {
    return disparity_right || stereo_confidence || min_confidence > 0;
  }
};

struct PreparedStereo {
  StereoJob job;
  ResponsePlan plan;
};

// Validates `options` alone (shared by stream settings and per-frame ones):
// every enum (outputs, encoding, frame_policy, also on unary calls), scales,
// min_confidence in [0, 1], PNG16 with OUTPUT_POINT_CLOUD. What needs the
// images or the calibration (OUTPUT_DEPTH / OUTPUT_POINT_CLOUD having a
// geometry, max_disparity against the width) is PrepareStereo's.
absl::StatusOr<ResponsePlan> PlanResponse(const depth::v1::StereoOptions& options);

// Validates and decodes `request` with `options` (the stream's settings or the
// frame's own) into a job. A gray pair (both images gray) stays
// single-channel for the engine, with RGB replicas in job.vfm_*_rgb for the
// VFM; one gray and one colour image is refused. With an unrectified
// calibration both views (and client mono maps) are remapped into the
// rectified frame before the engine. `still_open`, when set, runs between
// the two decodes and its error ends preparation (a call cancelled or past
// its deadline while the first view decoded spares the second).
absl::StatusOr<PreparedStereo> PrepareStereo(
    const depth::v1::StereoRequest& request, const depth::v1::StereoOptions& options,
    const RequestLimits& limits, const std::function<absl::Status()>& still_open = nullptr);

// The memory knobs of `options` into `job` (part of PrepareStereo):
// vol_downsample (unset: limits.default_vol_downsample; at most
// limits.max_vol_downsample), inference_scale (0 or finite >= 1) and
// allow_downscale. INVALID_ARGUMENT naming the field.
absl::Status ApplyMemoryOptions(const depth::v1::StereoOptions& options,
                                const RequestLimits& limits, StereoJob* job);

// Fills the maps of `response` per `plan` (masking by min_confidence, depth
// and points from plan.geometry, response.rectification); timings and
// identities are the caller's. INTERNAL when encoding fails or the engine
// left out the stereo confidence min_confidence needs.
absl::Status FillStereoResponse(const StereoJobResult& result, const ResponsePlan& plan,
                                depth::v1::StereoResponse* response);

// `map` in `encoding` for the response field `name`; INTERNAL naming it when
// encoding fails (requests are validated before compute, so that is ours).
absl::StatusOr<depth::v1::Map> EncodeResponseMap(const cv::Mat& map,
                                                 depth::v1::MapEncoding encoding,
                                                 float png16_scale, absl::string_view name);

// RESOURCE_EXHAUSTED when `maps` one-channel maps of width x height in
// `encoding` (plus `other_bytes`) cannot fit in limits.max_response_bytes
// (count a point cloud as 3; ResponsePlan::MapCount does); PNG16 always
// passes.
absl::Status CheckResponseFits(int maps, depth::v1::MapEncoding encoding, int width, int height,
                               int64_t other_bytes, const RequestLimits& limits);

}  // namespace depth::server

#endif  // DEPTH_SERVER_CODEC_STEREO_REQUEST_H_
