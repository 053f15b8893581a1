// The API's float maps on the wire, both ways: raw FLOAT32 and FLOAT16
// payloads and 16-bit PNGs with their scale. The one codec the server encodes
// with and the client decodes with. Pure functions; no blocking.
#ifndef DEPTH_PROTO_WIRE_MAP_CODEC_H_
#define DEPTH_PROTO_WIRE_MAP_CODEC_H_

#include <cstdint>
#include <optional>

#include <opencv2/core/mat.hpp>

#include "absl/status/statusor.h"
#include "depth/v1/depth_service.pb.h"

namespace depth::wire {

// KITTI's convention: disparity x 256 in 16-bit PNGs; the PNG16 default.
inline constexpr float kDefaultPng16Scale = 256.0f;

// value x scale rounded to CV_16UC1; values <= 0, non-finite ones and those
// beyond 65535 once scaled (none can be stored) are 0, invalid, as KITTI's
// format means it.
cv::Mat QuantizePng16(const cv::Mat& map, float scale = kDefaultPng16Scale);
// CV_16UC1 stored values back to float: stored / scale, 0 stays 0.
cv::Mat DequantizePng16(const cv::Mat& stored, float scale = kDefaultPng16Scale);

// A CV_32FC1 map (or a CV_32FC3 one, sent with channels = 3, values
// interleaved) in `encoding`; UNSPECIFIED means FLOAT32, png16_scale <= 0
// means kDefaultPng16Scale. INVALID_ARGUMENT for another matrix type, an
// unknown encoding or a 3-channel map as PNG16; INTERNAL when PNG encoding
// fails.
absl::StatusOr<v1::Map> EncodeMap(const cv::Mat& map, v1::MapEncoding encoding,
                                  float png16_scale);

// A Map back as CV_32FC1 (CV_32FC3 for channels = 3), whatever its encoding;
// PNG16 zeros (invalid) become 0. An empty Map (not returned) gives an empty
// matrix. DATA_LOSS when the payload does not match the declared size,
// channels or encoding.
absl::StatusOr<cv::Mat> DecodeMap(const v1::Map& map);

// The payload size of a width x height map of `channels` values per pixel in
// `encoding`, known before the map is computed for the raw encodings; nullopt
// for PNG16 (known only once compressed).
std::optional<int64_t> RawMapBytes(v1::MapEncoding encoding, int width, int height,
                                   int channels = 1);

}  // namespace depth::wire

#endif  // DEPTH_PROTO_WIRE_MAP_CODEC_H_
