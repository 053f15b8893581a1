// Converting between API messages and pipeline jobs: validating and decoding a
// StereoRequest / MonoRequest, and building the response from a job result.
// Shared by the unary and streaming calls. Errors are INVALID_ARGUMENT naming
// the offending field.
#ifndef DEPTH_SERVER_CODEC_STEREO_REQUEST_H_
#define DEPTH_SERVER_CODEC_STEREO_REQUEST_H_

#include <cstdint>

#include <opencv2/core/mat.hpp>

#include "absl/status/statusor.h"
#include "depth/v1/depth_service.pb.h"
#include "server/scheduling/depth_pipeline.h"
#include "server/codec/image_decoding.h"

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
  // Used when a request leaves options.vol_downsample unset (--vol_downsample).
  uint32_t default_vol_downsample = 0;
  // Largest vol_downsample the network supports.
  uint32_t max_vol_downsample = 6;
};

// Which maps to return and how.
struct ResponsePlan {
  bool disparity = false;
  bool confidence = false;
  bool scaled_mono_left = false;
  bool scaled_mono_right = false;
  bool mono_left = false;
  bool mono_right = false;
  bool depth = false;
  depth::v1::MapEncoding encoding = depth::v1::MAP_ENCODING_FLOAT32;
  float png16_scale = 0;
  double focal_baseline = 0;
};

struct PreparedStereo {
  StereoJob job;
  ResponsePlan plan;
};

// Validates `options` alone (shared by stream settings and per-frame ones).
absl::StatusOr<ResponsePlan> PlanResponse(const depth::v1::StereoOptions& options);

absl::StatusOr<PreparedStereo> PrepareStereo(const depth::v1::StereoRequest& request,
                                             const depth::v1::StereoOptions& options,
                                             const RequestLimits& limits);

// The memory knobs of `options` into `job` (part of PrepareStereo):
// vol_downsample (unset: limits.default_vol_downsample; at most
// limits.max_vol_downsample), inference_scale (0 or finite >= 1) and
// allow_downscale. INVALID_ARGUMENT naming the field.
absl::Status ApplyMemoryOptions(const depth::v1::StereoOptions& options,
                                const RequestLimits& limits, StereoJob* job);

// Fills the maps of `response` per `plan`; timings and identities are the
// caller's. Returns INTERNAL when encoding fails.
absl::Status FillStereoResponse(const StereoJobResult& result, const ResponsePlan& plan,
                                depth::v1::StereoResponse* response);

// RESOURCE_EXHAUSTED when `maps` maps of width x height in `encoding` (plus
// `other_bytes`) cannot fit in limits.max_response_bytes; PNG16 always passes.
absl::Status CheckResponseFits(int maps, depth::v1::MapEncoding encoding, int width, int height,
                               int64_t other_bytes, const RequestLimits& limits);

}  // namespace depth::server

#endif  // DEPTH_SERVER_CODEC_STEREO_REQUEST_H_
