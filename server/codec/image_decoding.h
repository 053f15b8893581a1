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
};
absl::StatusOr<EncodedSize> PeekEncodedSize(absl::string_view bytes,
                                            absl::string_view field);

enum class GrayHandling {
  // Gray inputs are replicated to three channels: always CV_8UC3 RGB.
  kReplicateToRgb,
  // Gray inputs (GRAY8, 1-channel PNG/JPEG) stay
  // single-channel: CV_8UC1, or CV_16UC1 for 16-bit files; colour inputs are
  // CV_8UC3 RGB as with kReplicateToRgb.
  kKeepGray,
};

enum class ExifOrientation {
  // A JPEG's EXIF orientation turns the image upright (as viewers show it).
  kApply,
  // The sensor's pixels as stored: calibrations refer to them.
  kIgnore,
};

// Decodes to CV_8UC3 RGB, or per `gray`. Alpha is dropped; 16-bit colour
// files keep their high bytes.
absl::StatusOr<cv::Mat> DecodeImage(const depth::v1::Image& image,
                                    absl::string_view field,
                                    const ImageLimits& limits,
                                    GrayHandling gray = GrayHandling::kReplicateToRgb,
                                    ExifOrientation orientation = ExifOrientation::kApply);

}  // namespace depth::server

#endif  // DEPTH_SERVER_CODEC_IMAGE_DECODING_H_
