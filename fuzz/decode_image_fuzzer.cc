// Encoded image bytes from the wire: header peeking and decoding must end in
// a status, never a crash, and a decoded image must match its header size.
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "server/codec/image_decoding.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const absl::string_view bytes(reinterpret_cast<const char*>(data), size);
  const absl::StatusOr<depth::server::EncodedSize> peeked =
      depth::server::PeekEncodedSize(bytes, "image.data");

  depth::v1::Image image;
  image.set_format(depth::v1::PIXEL_FORMAT_ENCODED);
  image.set_data(bytes.data(), bytes.size());
  // Small limit: the fuzzer should probe header checks, not allocate gigabytes.
  const depth::server::ImageLimits limits{.max_pixels = 512 * 512};
  const absl::StatusOr<cv::Mat> decoded = depth::server::DecodeImage(image, "image", limits);
  if (decoded.ok()) {
    if (!peeked.ok() || decoded->cols != peeked->width || decoded->rows != peeked->height ||
        decoded->type() != CV_8UC3) {
      std::abort();
    }
  }
  return 0;
}
