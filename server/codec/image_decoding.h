// Turning request images and mono maps into cv::Mat, validating every field.
// Errors are INVALID_ARGUMENT naming the field (e.g. "left.data"), or
// RESOURCE_EXHAUSTED-free: oversized images are INVALID_ARGUMENT too, checked
// from the encoded header before any pixel is decoded (decompression bombs).
#ifndef DEPTH_SERVER_CODEC_IMAGE_DECODING_H_
#define DEPTH_SERVER_CODEC_IMAGE_DECODING_H_

#include <cstdint>
#include "absl/strings/string_view.h"

#include <opencv2/core/mat.hpp>

#include "absl/status/statusor.h"
#include "depth/v1/depth_service.pb.h"

namespace depth::server {

struct ImageLimits {
  // Largest accepted width * height.
  uint64_t max_pixels = 4096ull * 4096ull;
};

// Width and height read from a PNG or JPEG header without decoding.
struct EncodedSize {
  int width = 0;
  int height = 0;
  bool gray = false;  // one channel: PNG colour type 0, JPEG with one component
};
absl::StatusOr<EncodedSize> PeekEncodedSize(absl::string_view bytes,
                                            absl::string_view field);

// Decodes to CV_8UC3 RGB (gray inputs are replicated to three channels).
absl::StatusOr<cv::Mat> DecodeImage(const depth::v1::Image& image,
                                    absl::string_view field,
                                    const ImageLimits& limits);

// As DecodeImage, but a gray source stays gray (a stereo pair of monochrome
// cameras takes the network's 1-channel path): GRAY8 and 8-bit gray PNG/JPEG
// give CV_8UC1, 16-bit gray PNG CV_16UC1; colour sources give CV_8UC3 RGB.
absl::StatusOr<cv::Mat> DecodeImageKeepingGray(const depth::v1::Image& image,
                                               absl::string_view field,
                                               const ImageLimits& limits);

}  // namespace depth::server

#endif  // DEPTH_SERVER_CODEC_IMAGE_DECODING_H_
