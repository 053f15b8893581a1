#include "client/wire_format.h"

#include <cstring>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "client/file_bytes.h"
#include "client/map_io.h"

namespace depth::client {
namespace {

// Copies a matrix's rows tightly packed into a byte string.
std::string PackedBytes(const cv::Mat& m) {
  const size_t row_bytes = m.cols * m.elemSize();
  std::string bytes(row_bytes * m.rows, '\0');
  for (int y = 0; y < m.rows; ++y) {
    std::memcpy(bytes.data() + y * row_bytes, m.ptr(y), row_bytes);
  }
  return bytes;
}

// A matrix over the payload of a raw map; DATA_LOSS when sizes disagree.
absl::StatusOr<cv::Mat> RawMap(const v1::Map& map, int type) {
  const cv::Mat view(map.height(), map.width(), type,
                     const_cast<char*>(map.data().data()));
  if (map.data().size() != view.total() * view.elemSize()) {
    return absl::DataLossError(absl::StrCat(
        "map payload of ", map.data().size(), " bytes does not hold ",
        map.width(), "x", map.height(), " values"));
  }
  return view;
}

}  // namespace

absl::StatusOr<v1::Image> EncodeImage(const cv::Mat& image) {
  if (image.empty() || image.depth() != CV_8U ||
      (image.channels() != 1 && image.channels() != 3 && image.channels() != 4)) {
    return absl::InvalidArgumentError(
        "expected a non-empty 8-bit gray, BGR or BGRA image");
  }
  v1::Image out;
  out.set_width(image.cols);
  out.set_height(image.rows);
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

absl::StatusOr<v1::Image> ReadEncodedImage(const std::string& path) {
  absl::StatusOr<std::string> bytes = ReadFileBytes(path);
  if (!bytes.ok()) return bytes.status();
  v1::Image out;
  out.set_format(v1::PIXEL_FORMAT_ENCODED);
  out.set_data(*std::move(bytes));
  return out;
}

absl::StatusOr<v1::MonoMap> EncodeMonoMap(const cv::Mat& map) {
  if (map.empty() || map.type() != CV_32FC1) {
    return absl::InvalidArgumentError("a mono map must be a non-empty CV_32FC1 matrix");
  }
  v1::MonoMap out;
  out.set_width(map.cols);
  out.set_height(map.rows);
  out.set_data(PackedBytes(map));
  return out;
}

absl::StatusOr<cv::Mat> DecodeMap(const v1::Map& map) {
  if (map.width() == 0 && map.height() == 0 && map.data().empty()) return cv::Mat();
  switch (map.encoding()) {
    case v1::MAP_ENCODING_UNSPECIFIED:
    case v1::MAP_ENCODING_FLOAT32: {
      absl::StatusOr<cv::Mat> view = RawMap(map, CV_32FC1);
      if (!view.ok()) return view.status();
      return view->clone();
    }
    case v1::MAP_ENCODING_FLOAT16: {
      absl::StatusOr<cv::Mat> view = RawMap(map, CV_16FC1);
      if (!view.ok()) return view.status();
      cv::Mat out;
      view->convertTo(out, CV_32FC1);
      return out;
    }
    case v1::MAP_ENCODING_PNG16: {
      const cv::Mat stored = cv::imdecode(
          cv::Mat(1, static_cast<int>(map.data().size()), CV_8UC1,
                  const_cast<char*>(map.data().data())),
          cv::IMREAD_UNCHANGED);
      if (stored.type() != CV_16UC1 || stored.cols != int(map.width()) ||
          stored.rows != int(map.height())) {
        return absl::DataLossError(absl::StrCat(
            "PNG16 map payload is not a ", map.width(), "x", map.height(),
            " 16-bit gray PNG"));
      }
      return DequantizePng16(stored, map.scale() > 0 ? map.scale() : kKittiPng16Scale);
    }
    default:
      return absl::DataLossError(absl::StrCat("unknown map encoding ", map.encoding()));
  }
}

absl::StatusOr<v1::Map> EncodeMap(const cv::Mat& map, v1::MapEncoding encoding,
                                  float png16_scale) {
  if (map.empty() || map.type() != CV_32FC1) {
    return absl::InvalidArgumentError("a map must be a non-empty CV_32FC1 matrix");
  }
  v1::Map out;
  out.set_width(map.cols);
  out.set_height(map.rows);
  out.set_encoding(encoding == v1::MAP_ENCODING_UNSPECIFIED ? v1::MAP_ENCODING_FLOAT32
                                                            : encoding);
  out.set_scale(1.0f);
  switch (out.encoding()) {
    case v1::MAP_ENCODING_FLOAT16: {
      cv::Mat half;
      map.convertTo(half, CV_16FC1);
      out.set_data(PackedBytes(half));
      break;
    }
    case v1::MAP_ENCODING_PNG16: {
      const float scale = png16_scale > 0 ? png16_scale : kKittiPng16Scale;
      std::vector<uint8_t> png;
      cv::imencode(".png", QuantizePng16(map, scale), png);
      out.set_scale(scale);
      out.set_data(png.data(), png.size());
      break;
    }
    default:
      out.set_data(PackedBytes(map));
  }
  return out;
}

}  // namespace depth::client
