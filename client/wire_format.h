// Conversions between OpenCV matrices and the API's Image, MonoMap and Map.
#ifndef DEPTH_CLIENT_WIRE_FORMAT_H_
#define DEPTH_CLIENT_WIRE_FORMAT_H_

#include <string>

#include <opencv2/core/mat.hpp>

#include "absl/status/statusor.h"
#include "depth/v1/depth_service.pb.h"

namespace depth::client {

// Raw pixels of an 8-bit matrix as cv::imread returns it: 1 channel becomes
// GRAY8, 3 channels (BGR) and 4 channels (BGRA, alpha dropped) become RGB8.
// INVALID_ARGUMENT for an empty matrix or another depth / channel count.
absl::StatusOr<v1::Image> EncodeImage(const cv::Mat& image);

// The file's bytes as an ENCODED image (PNG or JPEG, decoded by the server),
// which is smaller on the wire than raw pixels. NOT_FOUND naming the path.
absl::StatusOr<v1::Image> ReadEncodedImage(const std::string& path);

// A CV_32FC1 matrix as a MonoMap. INVALID_ARGUMENT for another type.
absl::StatusOr<v1::MonoMap> EncodeMonoMap(const cv::Mat& map);

// A Map as CV_32FC1, whatever its encoding; PNG16 zeros (invalid) become 0.
// An empty Map (not returned) gives an empty matrix. DATA_LOSS when the
// payload does not match the declared size or encoding.
absl::StatusOr<cv::Mat> DecodeMap(const v1::Map& map);

// A CV_32FC1 matrix as a Map in `encoding`; `png16_scale` <= 0 means 256.
// Used by servers and test doubles. INVALID_ARGUMENT for another type.
absl::StatusOr<v1::Map> EncodeMap(const cv::Mat& map, v1::MapEncoding encoding,
                                  float png16_scale);

}  // namespace depth::client

#endif  // DEPTH_CLIENT_WIRE_FORMAT_H_
