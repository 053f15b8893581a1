// Serialising float maps into response messages in the encoding a client asked
// for: raw float32, raw float16, or 16-bit PNG with its scale stated.
#ifndef DEPTH_SERVER_MAP_ENCODING_H_
#define DEPTH_SERVER_MAP_ENCODING_H_

#include <cstdint>
#include <optional>

#include <opencv2/core/mat.hpp>

#include "absl/status/status.h"
#include "depth/v1/depth_service.pb.h"

namespace depth::server {

inline constexpr float kDefaultPng16Scale = 256.0f;

// `map` is CV_32FC1. PNG16 stores round(value * scale), clamped to [0, 65535];
// png16_scale <= 0 selects kDefaultPng16Scale.
absl::Status EncodeMap(const cv::Mat& map, depth::v1::MapEncoding encoding,
                       float png16_scale, depth::v1::Map* out);

// The payload size of a width x height map in `encoding`, known before the
// map is computed for the raw encodings; nullopt for PNG16 (known only once
// compressed).
std::optional<int64_t> RawMapBytes(depth::v1::MapEncoding encoding, int width, int height);

}  // namespace depth::server

#endif  // DEPTH_SERVER_MAP_ENCODING_H_
