#include "proto/wire/image_codec.h"

#include <cstdint>
#include <cstring>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "proto/wire/packed_bytes.h"

namespace depth::wire {
namespace {

absl::Status Invalid(absl::string_view field, absl::string_view what) {
  return absl::InvalidArgumentError(absl::StrCat(field, ": ", what));
}

}  // namespace

absl::StatusOr<v1::Image> EncodeImage(const cv::Mat& image) {
  if (image.empty() || image.depth() != CV_8U ||
      (image.channels() != 1 && image.channels() != 3 && image.channels() != 4)) {
    return absl::InvalidArgumentError("expected a non-empty 8-bit gray, BGR or BGRA image");
  }
  v1::Image out;
  out.set_width(uint32_t(image.cols));
  out.set_height(uint32_t(image.rows));
  if (image.channels() == 1) {
    out.set_format(v1::PIXEL_FORMAT_GRAY8);
    out.set_data(PackedBytes(image));
    return out;
  }
  cv::Mat rgb;
  cv::cvtColor(image, rgb, image.channels() == 3 ? cv::COLOR_BGR2RGB : cv::COLOR_BGRA2RGB);
  out.set_format(v1::PIXEL_FORMAT_RGB8);
  out.set_data(PackedBytes(rgb));
  return out;
}

absl::StatusOr<cv::Mat> DecodeRawImage(const v1::Image& image, absl::string_view field) {
  const bool rgb = image.format() == v1::PIXEL_FORMAT_RGB8;
  if (!rgb && image.format() != v1::PIXEL_FORMAT_GRAY8) {
    return Invalid(absl::StrCat(field, ".format"), "not a raw pixel format");
  }
  const uint64_t w = image.width(), h = image.height();
  if (w == 0 || h == 0) return Invalid(field, "zero width or height");
  const uint64_t row_bytes = w * (rgb ? 3 : 1);
  const uint64_t stride = image.stride() == 0 ? row_bytes : image.stride();
  if (stride < row_bytes) {
    return Invalid(absl::StrCat(field, ".stride"),
                   absl::StrCat(stride, " is less than a row (", row_bytes, " bytes)"));
  }
  // The last row need not be padded to the full stride.
  const uint64_t expected = stride * (h - 1) + row_bytes;
  if (image.data().size() != expected && image.data().size() != stride * h) {
    return Invalid(absl::StrCat(field, ".data"),
                   absl::StrCat("holds ", image.data().size(), " bytes, expected ", stride * h,
                                " for ", w, "x", h));
  }
  const cv::Mat view(int(h), int(w), rgb ? CV_8UC3 : CV_8UC1,
                     const_cast<char*>(image.data().data()), size_t(stride));
  return view.clone();
}

absl::StatusOr<v1::MonoMap> EncodeMonoMap(const cv::Mat& map) {
  if (map.empty() || map.type() != CV_32FC1) {
    return absl::InvalidArgumentError("a mono map must be a non-empty CV_32FC1 matrix");
  }
  v1::MonoMap out;
  out.set_width(uint32_t(map.cols));
  out.set_height(uint32_t(map.rows));
  out.set_data(PackedBytes(map));
  return out;
}

absl::StatusOr<cv::Mat> DecodeMonoMap(const v1::MonoMap& map, absl::string_view field, int width,
                                      int height) {
  if (int64_t(map.width()) != width || int64_t(map.height()) != height) {
    return Invalid(field, absl::StrCat(map.width(), "x", map.height(),
                                       " does not match the image size ", width, "x", height));
  }
  const size_t expected = size_t(width) * size_t(height) * sizeof(float);
  if (map.data().size() != expected) {
    return Invalid(absl::StrCat(field, ".data"),
                   absl::StrCat("holds ", map.data().size(), " bytes, expected ", expected));
  }
  cv::Mat out(height, width, CV_32FC1);
  std::memcpy(out.data, map.data().data(), expected);
  if (!cv::checkRange(out, /*quiet=*/true)) {
    return Invalid(absl::StrCat(field, ".data"), "holds NaN or Inf");
  }
  return out;
}

}  // namespace depth::wire
