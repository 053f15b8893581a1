#include "client/map_io.h"

#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "absl/strings/str_cat.h"
#include "client/file_bytes.h"

namespace depth::client {
namespace {

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__,
              "PFM and wire maps are written in host byte order");

bool IsValid(float v, bool nonpositive_invalid) {
  return std::isfinite(v) && (!nonpositive_invalid || v > 0.0f);
}

absl::Status RequireFloatMap(const cv::Mat& map) {
  if (map.empty() || map.type() != CV_32FC1) {
    return absl::InvalidArgumentError("expected a non-empty CV_32FC1 map");
  }
  return absl::OkStatus();
}

// Reads one whitespace-delimited header token starting at `pos`.
std::string HeaderToken(const std::string& bytes, size_t& pos) {
  while (pos < bytes.size() && std::isspace(static_cast<unsigned char>(bytes[pos]))) ++pos;
  const size_t start = pos;
  while (pos < bytes.size() && !std::isspace(static_cast<unsigned char>(bytes[pos]))) ++pos;
  return bytes.substr(start, pos - start);
}

}  // namespace

absl::Status WritePfm(const std::string& path, const cv::Mat& map) {
  if (absl::Status s = RequireFloatMap(map); !s.ok()) return s;
  std::ofstream out(path, std::ios::binary);
  const std::string header = absl::StrCat("Pf\n", map.cols, " ", map.rows, "\n-1\n");
  out.write(header.data(), static_cast<std::streamsize>(header.size()));
  for (int y = map.rows - 1; y >= 0; --y) {
    out.write(map.ptr<char>(y), static_cast<std::streamsize>(map.cols * sizeof(float)));
  }
  out.close();
  if (!out) return absl::InternalError(absl::StrCat("cannot write ", path));
  return absl::OkStatus();
}

absl::StatusOr<cv::Mat> ReadPfm(const std::string& path) {
  absl::StatusOr<std::string> bytes = ReadFileBytes(path);
  if (!bytes.ok()) return bytes.status();
  size_t pos = 0;
  const std::string magic = HeaderToken(*bytes, pos);
  if (magic == "PF") {
    return absl::InvalidArgumentError(absl::StrCat(path, " is a colour PFM; expected one channel"));
  }
  const std::string width = HeaderToken(*bytes, pos);
  const std::string height = HeaderToken(*bytes, pos);
  const std::string scale = HeaderToken(*bytes, pos);
  int cols = 0, rows = 0;
  double scale_value = 0;
  try {
    cols = std::stoi(width);
    rows = std::stoi(height);
    scale_value = std::stod(scale);
  } catch (const std::exception&) {
    cols = rows = 0;
  }
  // The raster starts after exactly one whitespace byte following the scale.
  ++pos;
  if (magic != "Pf" || cols <= 0 || rows <= 0 || scale_value == 0 ||
      bytes->size() < pos + size_t(cols) * rows * sizeof(float)) {
    return absl::DataLossError(absl::StrCat(path, " is not a valid grayscale PFM file"));
  }
  cv::Mat map(rows, cols, CV_32FC1);
  const char* raster = bytes->data() + pos;
  const size_t row_bytes = size_t(cols) * sizeof(float);
  for (int y = 0; y < rows; ++y) {
    std::memcpy(map.ptr<char>(rows - 1 - y), raster + y * row_bytes, row_bytes);
  }
  if (scale_value > 0) {  // Big-endian file.
    for (int y = 0; y < rows; ++y) {
      auto* word = map.ptr<uint32_t>(y);
      for (int x = 0; x < cols; ++x) word[x] = __builtin_bswap32(word[x]);
    }
  }
  return map;
}

absl::Status WritePng16(const std::string& path, const cv::Mat& map, float scale) {
  if (absl::Status s = RequireFloatMap(map); !s.ok()) return s;
  if (!cv::imwrite(path, wire::QuantizePng16(map, scale))) {
    return absl::InternalError(absl::StrCat("cannot write ", path));
  }
  return absl::OkStatus();
}

absl::Status WriteDepthPngMillimetres(const std::string& path, const cv::Mat& depth_m) {
  if (absl::Status s = RequireFloatMap(depth_m); !s.ok()) return s;
  cv::Mat stored(depth_m.size(), CV_16UC1);
  for (int y = 0; y < depth_m.rows; ++y) {
    const float* d = depth_m.ptr<float>(y);
    uint16_t* out = stored.ptr<uint16_t>(y);
    for (int x = 0; x < depth_m.cols; ++x) {
      // Round half to even, like numpy.rint in the Python client.
      const double mm = std::nearbyint(double(d[x]) * 1000.0);
      out[x] = std::isfinite(mm) && mm > 0 && mm <= 65535 ? static_cast<uint16_t>(mm) : 0;
    }
  }
  if (!cv::imwrite(path, stored)) return absl::InternalError(absl::StrCat("cannot write ", path));
  return absl::OkStatus();
}

absl::StatusOr<cv::Mat> ReadPng16(const std::string& path, float scale) {
  absl::StatusOr<std::string> bytes = ReadFileBytes(path);
  if (!bytes.ok()) return bytes.status();
  const cv::Mat stored = cv::imdecode(
      cv::Mat(1, static_cast<int>(bytes->size()), CV_8UC1, bytes->data()),
      cv::IMREAD_UNCHANGED);
  if (stored.type() != CV_16UC1) {
    return absl::DataLossError(absl::StrCat(path, " is not a 16-bit grayscale PNG"));
  }
  return wire::DequantizePng16(stored, scale);
}

cv::Mat Colorize(const cv::Mat& map, const ColorizeOptions& options) {
  cv::Mat valid(map.size(), CV_8UC1);
  float lo = INFINITY, hi = -INFINITY;
  for (int y = 0; y < map.rows; ++y) {
    const float* in = map.ptr<float>(y);
    uint8_t* mask = valid.ptr<uint8_t>(y);
    for (int x = 0; x < map.cols; ++x) {
      mask[x] = IsValid(in[x], options.nonpositive_invalid) ? 255 : 0;
      if (mask[x]) {
        lo = std::min(lo, in[x]);
        hi = std::max(hi, in[x]);
      }
    }
  }
  lo = options.min_value.value_or(lo);
  hi = options.max_value.value_or(hi);
  const double range = hi > lo ? hi - lo : 1.0;
  cv::Mat gray;
  map.convertTo(gray, CV_8UC1, 255.0 / range, -lo * 255.0 / range);  // Saturates.
  cv::Mat color;
  cv::applyColorMap(gray, color, options.colormap);
  color.setTo(cv::Scalar::all(0), ~valid);
  return color;
}

}  // namespace depth::client
