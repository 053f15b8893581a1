#include "proto/wire/map_codec.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "absl/strings/str_cat.h"
#include "proto/wire/packed_bytes.h"

namespace depth::wire {
namespace {

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__,
              "wire maps are little-endian and copied in host byte order");

int MapChannels(const v1::Map& map) { return map.channels() == 0 ? 1 : int(map.channels()); }

// A matrix over the payload of a raw map; DATA_LOSS when sizes disagree.
absl::StatusOr<cv::Mat> RawView(const v1::Map& map, int depth) {
  const cv::Mat view(int(map.height()), int(map.width()), CV_MAKETYPE(depth, MapChannels(map)),
                     const_cast<char*>(map.data().data()));
  if (map.data().size() != view.total() * view.elemSize()) {
    return absl::DataLossError(absl::StrCat("map payload of ", map.data().size(),
                                            " bytes does not hold ", map.width(), "x",
                                            map.height(), "x", MapChannels(map), " values"));
  }
  return view;
}

}  // namespace

cv::Mat QuantizePng16(const cv::Mat& map, float scale) {
  cv::Mat stored(map.size(), CV_16UC1);
  for (int y = 0; y < map.rows; ++y) {
    const float* in = map.ptr<float>(y);
    auto* out = stored.ptr<uint16_t>(y);
    for (int x = 0; x < map.cols; ++x) {
      const double stored = std::round(double(in[x]) * scale);
      // Beyond 65535 is invalid, not saturated: a clamped value would read
      // back as a plausible wrong one.
      out[x] = stored > 0 && stored <= 65535 ? static_cast<uint16_t>(stored) : 0;
    }
  }
  return stored;
}

cv::Mat DequantizePng16(const cv::Mat& stored, float scale) {
  cv::Mat map;
  stored.convertTo(map, CV_32FC1, 1.0 / scale);
  return map;
}

absl::StatusOr<v1::Map> EncodeMap(const cv::Mat& map, v1::MapEncoding encoding,
                                  float png16_scale) {
  if (map.empty() || (map.type() != CV_32FC1 && map.type() != CV_32FC3)) {
    return absl::InvalidArgumentError("a map must be a non-empty CV_32FC1 or CV_32FC3 matrix");
  }
  v1::Map out;
  out.set_width(uint32_t(map.cols));
  out.set_height(uint32_t(map.rows));
  if (map.channels() > 1) out.set_channels(uint32_t(map.channels()));
  out.set_scale(1.0f);
  switch (encoding) {
    case v1::MAP_ENCODING_UNSPECIFIED:
    case v1::MAP_ENCODING_FLOAT32:
      out.set_encoding(v1::MAP_ENCODING_FLOAT32);
      out.set_data(PackedBytes(map));
      return out;
    case v1::MAP_ENCODING_FLOAT16: {
      cv::Mat half;
      map.convertTo(half, CV_MAKETYPE(CV_16F, map.channels()));
      out.set_encoding(v1::MAP_ENCODING_FLOAT16);
      out.set_data(PackedBytes(half));
      return out;
    }
    case v1::MAP_ENCODING_PNG16: {
      if (map.channels() > 1) {
        return absl::InvalidArgumentError("PNG16 holds one value per pixel: use FLOAT32 or FLOAT16");
      }
      const float scale = png16_scale > 0 ? png16_scale : kDefaultPng16Scale;
      std::vector<unsigned char> png;
      if (!cv::imencode(".png", QuantizePng16(map, scale), png)) {
        return absl::InternalError("PNG16 encoding failed");
      }
      out.set_encoding(v1::MAP_ENCODING_PNG16);
      out.set_scale(scale);
      out.set_data(reinterpret_cast<const char*>(png.data()), png.size());
      return out;
    }
    default:
      return absl::InvalidArgumentError(
          absl::StrCat("unknown map encoding ", int(encoding)));
  }
}

absl::StatusOr<cv::Mat> DecodeMap(const v1::Map& map) {
  if (map.width() == 0 && map.height() == 0 && map.data().empty()) return cv::Mat();
  if (MapChannels(map) != 1 && MapChannels(map) != 3) {
    return absl::DataLossError(absl::StrCat("map with ", map.channels(), " channels"));
  }
  switch (map.encoding()) {
    case v1::MAP_ENCODING_UNSPECIFIED:
    case v1::MAP_ENCODING_FLOAT32: {
      absl::StatusOr<cv::Mat> view = RawView(map, CV_32F);
      if (!view.ok()) return view.status();
      return view->clone();
    }
    case v1::MAP_ENCODING_FLOAT16: {
      absl::StatusOr<cv::Mat> view = RawView(map, CV_16F);
      if (!view.ok()) return view.status();
      cv::Mat out;
      view->convertTo(out, CV_MAKETYPE(CV_32F, MapChannels(map)));
      return out;
    }
    case v1::MAP_ENCODING_PNG16: {
      const cv::Mat stored = cv::imdecode(
          cv::Mat(1, int(map.data().size()), CV_8UC1, const_cast<char*>(map.data().data())),
          cv::IMREAD_UNCHANGED);
      if (MapChannels(map) != 1 || stored.type() != CV_16UC1 ||
          stored.cols != int(map.width()) || stored.rows != int(map.height())) {
        return absl::DataLossError(absl::StrCat("PNG16 map payload is not a ", map.width(), "x",
                                                map.height(), " 16-bit gray PNG"));
      }
      return DequantizePng16(stored, map.scale() > 0 ? map.scale() : kDefaultPng16Scale);
    }
    default:
      return absl::DataLossError(absl::StrCat("unknown map encoding ", map.encoding()));
  }
}

std::optional<int64_t> RawMapBytes(v1::MapEncoding encoding, int width, int height,
                                   int channels) {
  const int64_t values = int64_t(width) * height * channels;
  switch (encoding) {
    case v1::MAP_ENCODING_UNSPECIFIED:
    case v1::MAP_ENCODING_FLOAT32: return values * 4;
    case v1::MAP_ENCODING_FLOAT16: return values * 2;
    default: return std::nullopt;
  }
}

}  // namespace depth::wire
