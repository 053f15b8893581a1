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

// The largest max_pixels the decoder holds: a CV_8UC3 image's byte count
// (3 x pixels) stays within an int, as OpenCV's codecs compute it (imdecode
// itself refuses above 2^30 pixels, CV_IO_MAX_IMAGE_PIXELS).
inline constexpr uint64_t kMaxPixelsLimit = uint64_t{1} << 29;

struct ImageLimits {
  // Largest accepted width * height (at most kMaxPixelsLimit).
  uint64_t max_pixels = 4096ull * 4096ull;
  // Most scans (SOS segments) a JPEG may hold. Each progressive scan costs a
  // pass over every coefficient, so thousands of repeated scans in a small
  // file cost seconds of CPU; cameras write 1 (baseline), libjpeg's
  // progressive mode 10, optimising encoders rarely 20.
  uint32_t max_jpeg_scans = 64;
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

// Decodes to CV_8UC3 RGB, or per `gray`, decoding each file once. Alpha is
// dropped; 16-bit colour files keep their high bytes. Sizes (max_pixels) and
// a JPEG's scan count (max_jpeg_scans) are checked from the encoded markers
// before any pixel is decoded.
absl::StatusOr<cv::Mat> DecodeImage(const depth::v1::Image& image,
                                    absl::string_view field,
                                    const ImageLimits& limits,
                                    GrayHandling gray = GrayHandling::kReplicateToRgb,
                                    ExifOrientation orientation = ExifOrientation::kApply);

}  // namespace depth::server

#endif  // DEPTH_SERVER_CODEC_IMAGE_DECODING_H_
