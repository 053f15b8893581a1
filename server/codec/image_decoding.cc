#include "server/codec/image_decoding.h"

#include <cmath>
#include <cstring>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "proto/wire/image_codec.h"

namespace depth::server {
namespace {

absl::Status Invalid(absl::string_view field, absl::string_view what) {
  return absl::InvalidArgumentError(absl::StrCat(field, ": ", what));
}

uint32_t BigEndian32(const unsigned char* p) {
  return (uint32_t{p[0]} << 24) | (uint32_t{p[1]} << 16) | (uint32_t{p[2]} << 8) | p[3];
}

uint16_t BigEndian16(const unsigned char* p) { return uint16_t(p[0] << 8 | p[1]); }

absl::StatusOr<EncodedSize> PeekPngSize(absl::string_view bytes, absl::string_view field) {
  // Signature (8) + IHDR length (4) + "IHDR" (4) + width (4) + height (4).
  if (bytes.size() < 24) return Invalid(field, "truncated PNG header");
  const auto* p = reinterpret_cast<const unsigned char*>(bytes.data());
  if (std::memcmp(p + 12, "IHDR", 4) != 0) return Invalid(field, "PNG without IHDR");
  const uint32_t w = BigEndian32(p + 16), h = BigEndian32(p + 20);
  if (w > INT32_MAX || h > INT32_MAX) return Invalid(field, "PNG dimensions out of range");
  return EncodedSize{int(w), int(h)};
}

// FF D9, possibly followed by zero padding.
bool EndsWithEndOfImage(absl::string_view bytes) {
  size_t end = bytes.size();
  while (end > 0 && bytes[end - 1] == '\0') --end;
  return end >= 2 && static_cast<unsigned char>(bytes[end - 2]) == 0xFF &&
         static_cast<unsigned char>(bytes[end - 1]) == 0xD9;
}

absl::StatusOr<EncodedSize> PeekJpegSize(absl::string_view bytes, absl::string_view field) {
  const auto* p = reinterpret_cast<const unsigned char*>(bytes.data());
  size_t i = 2;
  while (i + 4 <= bytes.size()) {
    if (p[i] != 0xFF) return Invalid(field, "corrupt JPEG marker stream");
    const unsigned char marker = p[i + 1];
    if (marker == 0xFF) {  // fill byte
      ++i;
      continue;
    }
    if (marker == 0xD8 || (marker >= 0xD0 && marker <= 0xD7) || marker == 0x01) {
      i += 2;
      continue;
    }
    const uint16_t length = BigEndian16(p + i + 2);
    if (length < 2) return Invalid(field, "corrupt JPEG segment length");
    const bool is_frame_header = marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 &&
                                 marker != 0xC8 && marker != 0xCC;
    if (is_frame_header) {
      if (i + 9 > bytes.size()) break;
      if (!EndsWithEndOfImage(bytes)) {
        // libjpeg would pad a file cut inside its scan with grey, silently.
        return Invalid(field, "truncated JPEG: no end-of-image marker");
      }
      return EncodedSize{BigEndian16(p + i + 7), BigEndian16(p + i + 5)};
    }
    i += 2 + length;
  }
  return Invalid(field, "truncated JPEG: no frame header");
}

// CV_16UC3 to CV_8UC3 by dropping each value's low byte (convertTo would
// round instead).
cv::Mat HighBytes(const cv::Mat& wide) {
  cv::Mat narrow(wide.size(), CV_8UC(wide.channels()));
  const int values = wide.cols * wide.channels();
  for (int y = 0; y < wide.rows; ++y) {
    const uint16_t* in = wide.ptr<uint16_t>(y);
    uint8_t* out = narrow.ptr<uint8_t>(y);
    for (int x = 0; x < values; ++x) out[x] = uint8_t(in[x] >> 8);
  }
  return narrow;
}

// Number of SOS segments, walking the marker stream and skipping each scan's
// entropy-coded data (where FF is followed by 00, a restart marker or fill).
// Stops at EOI or the end of the bytes; the decoder judges what is corrupt.
uint64_t CountJpegScans(absl::string_view bytes) {
  const auto* p = reinterpret_cast<const unsigned char*>(bytes.data());
  const size_t n = bytes.size();
  uint64_t scans = 0;
  size_t i = 2;
  while (i + 1 < n) {
    if (p[i] != 0xFF) {  // entropy-coded data: jump to the next FF
      const void* next = std::memchr(p + i, 0xFF, n - i);
      if (next == nullptr) break;
      i = size_t(static_cast<const unsigned char*>(next) - p);
      continue;
    }
    const unsigned char marker = p[i + 1];
    if (marker == 0xFF) {  // fill byte
      ++i;
      continue;
    }
    if (marker == 0x00 || marker == 0x01 || (marker >= 0xD0 && marker <= 0xD8)) {
      i += 2;  // stuffed byte, TEM, restart marker, SOI: no length
      continue;
    }
    if (marker == 0xD9) break;  // EOI
    if (i + 4 > n) break;
    if (marker == 0xDA) ++scans;
    i += 2 + BigEndian16(p + i + 2);
  }
  return scans;
}

}  // namespace

absl::StatusOr<EncodedSize> PeekEncodedSize(absl::string_view bytes, absl::string_view field) {
  static constexpr unsigned char kPng[] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  if (bytes.size() >= 8 && std::memcmp(bytes.data(), kPng, 8) == 0) {
    return PeekPngSize(bytes, field);
  }
  if (bytes.size() >= 3 && static_cast<unsigned char>(bytes[0]) == 0xFF &&
      static_cast<unsigned char>(bytes[1]) == 0xD8) {
    return PeekJpegSize(bytes, field);
  }
  if (bytes.empty()) return Invalid(field, "empty image");
  return Invalid(field, "not a PNG or JPEG file");
}

absl::StatusOr<cv::Mat> DecodeImage(const depth::v1::Image& image, absl::string_view field,
                                    const ImageLimits& limits, GrayHandling gray,
                                    ExifOrientation orientation) {
  const bool keep_gray = gray == GrayHandling::kKeepGray;
  const std::string data_field = absl::StrCat(field, ".data");
  auto check_size = [&](uint64_t w, uint64_t h) -> absl::Status {
    if (w == 0 || h == 0) return Invalid(field, "zero width or height");
    if (w * h > limits.max_pixels) {
      return Invalid(field, absl::StrCat(w, "x", h, " exceeds max_pixels ", limits.max_pixels));
    }
    return absl::OkStatus();
  };

  switch (image.format()) {
    case depth::v1::PIXEL_FORMAT_UNSPECIFIED:
    case depth::v1::PIXEL_FORMAT_ENCODED: {
      absl::StatusOr<EncodedSize> size = PeekEncodedSize(image.data(), data_field);
      if (!size.ok()) return size.status();
      if (absl::Status s = check_size(size->width, size->height); !s.ok()) return s;
      if (static_cast<unsigned char>(image.data()[0]) == 0xFF) {
        const uint64_t scans = CountJpegScans(image.data());
        if (scans > limits.max_jpeg_scans) {
          return Invalid(data_field, absl::StrCat("JPEG with ", scans,
                                                  " scans exceeds max_jpeg_scans ",
                                                  limits.max_jpeg_scans));
        }
      }
      const cv::Mat buffer(1, int(image.data().size()), CV_8UC1,
                           const_cast<char*>(image.data().data()));
      // ANYCOLOR | ANYDEPTH keeps a gray file's single channel and 16 bits
      // (and drops alpha, applies EXIF orientation like IMREAD_COLOR unless
      // told to ignore it).
      const int orientation_flag =
          orientation == ExifOrientation::kIgnore ? cv::IMREAD_IGNORE_ORIENTATION : 0;
      cv::Mat decoded;
      try {
        decoded = cv::imdecode(
            buffer, (keep_gray ? cv::IMREAD_ANYCOLOR | cv::IMREAD_ANYDEPTH : cv::IMREAD_COLOR) |
                        orientation_flag);
      } catch (const cv::Exception&) {
        decoded = cv::Mat();
      }
      if (keep_gray && !decoded.empty() && decoded.channels() == 1) {
        if (decoded.cols != size->width || decoded.rows != size->height) {
          return Invalid(data_field, "decoded size differs from its header");
        }
        return decoded;
      }
      if (decoded.empty()) return Invalid(data_field, "undecodable image");
      // A 16-bit colour file: its high bytes, as the colour path's decoder
      // keeps them (libpng's strip_16), without decoding it again.
      if (decoded.depth() == CV_16U) decoded = HighBytes(decoded);
      if (decoded.cols != size->width || decoded.rows != size->height) {
        return Invalid(data_field, "decoded size differs from its header");
      }
      cv::cvtColor(decoded, decoded, cv::COLOR_BGR2RGB);
      return decoded;
    }
    case depth::v1::PIXEL_FORMAT_RGB8:
    case depth::v1::PIXEL_FORMAT_GRAY8: {
      if (absl::Status s = check_size(image.width(), image.height()); !s.ok()) return s;
      absl::StatusOr<cv::Mat> raw = wire::DecodeRawImage(image, field);
      if (!raw.ok() || raw->channels() == 3 || keep_gray) return raw;
      cv::Mat rgb;
      cv::cvtColor(*raw, rgb, cv::COLOR_GRAY2RGB);
      return rgb;
    }
    default:
      return Invalid(absl::StrCat(field, ".format"),
                     absl::StrCat("unknown pixel format ", int(image.format())));
  }
}

}  // namespace depth::server
