// Serialising float maps into response messages in the encoding a client asked
// for: raw float32, raw float16, or 16-bit PNG with its scale stated.
#ifndef DEPTH_SERVER_MAP_ENCODING_H_
#define DEPTH_SERVER_MAP_ENCODING_H_

#include <opencv2/core/mat.hpp>

#include "absl/status/status.h"
#include "depth/v1/depth_service.pb.h"

namespace depth::server {

inline constexpr float kDefaultPng16Scale = 256.0f;

// `map` is CV_32FC1. PNG16 stores round(value * scale), clamped to [0, 65535];
// png16_scale <= 0 selects kDefaultPng16Scale.
absl::Status EncodeMap(const cv::Mat& map, depth::v1::MapEncoding encoding,
                       float png16_scale, depth::v1::Map* out);

}  // namespace depth::server

#endif  // DEPTH_SERVER_MAP_ENCODING_H_
