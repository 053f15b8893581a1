// Validating and decoding a MonoRequest. Errors are INVALID_ARGUMENT naming
// the field, RESOURCE_EXHAUSTED when the answer cannot fit in a message.
#ifndef DEPTH_SERVER_CODEC_MONO_REQUEST_H_
#define DEPTH_SERVER_CODEC_MONO_REQUEST_H_

#include <opencv2/core/mat.hpp>

#include "absl/status/statusor.h"
#include "depth/v1/depth_service.pb.h"
#include "server/codec/stereo_request.h"

namespace depth::server {

// The request's image as CV_8UC3 RGB (a gray image replicated).
absl::StatusOr<cv::Mat> PrepareMono(const depth::v1::MonoRequest& request,
                                    const RequestLimits& limits);

}  // namespace depth::server

#endif  // DEPTH_SERVER_CODEC_MONO_REQUEST_H_
