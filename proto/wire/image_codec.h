// The API's images and client mono maps on the wire, both ways: raw RGB8 /
// GRAY8 pixels with width, height and stride, and float32 mono maps. Encoded
// (PNG/JPEG) images are the server's to decode (server/codec). Pure
// functions; no blocking.
#ifndef DEPTH_PROTO_WIRE_IMAGE_CODEC_H_
#define DEPTH_PROTO_WIRE_IMAGE_CODEC_H_

#include <opencv2/core/mat.hpp>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "depth/v1/depth_service.pb.h"

namespace depth::wire {

// Raw pixels of an 8-bit matrix as cv::imread returns it: 1 channel becomes
// GRAY8, 3 channels (BGR) and 4 channels (BGRA, alpha dropped) become RGB8.
// INVALID_ARGUMENT for an empty matrix or another depth / channel count.
absl::StatusOr<v1::Image> EncodeImage(const cv::Mat& image);

// A raw RGB8 or GRAY8 image as CV_8UC3 (RGB order) or CV_8UC1, copied out of
// the message. INVALID_ARGUMENT naming `field` (e.g. "left.stride") for a
// zero size, a stride shorter than a row or a payload of the wrong length.
// The caller checks its own size limits first.
absl::StatusOr<cv::Mat> DecodeRawImage(const v1::Image& image, absl::string_view field);

// A CV_32FC1 matrix as a MonoMap. INVALID_ARGUMENT for another type.
absl::StatusOr<v1::MonoMap> EncodeMonoMap(const cv::Mat& map);

// A MonoMap as CV_32FC1, checking its size against the image's and that every
// value is finite. INVALID_ARGUMENT naming `field`.
absl::StatusOr<cv::Mat> DecodeMonoMap(const v1::MonoMap& map, absl::string_view field, int width,
                                      int height);

}  // namespace depth::wire

#endif  // DEPTH_PROTO_WIRE_IMAGE_CODEC_H_
