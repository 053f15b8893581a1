#include "server/map_encoding.h"

#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "absl/strings/str_cat.h"

namespace depth::server {

std::optional<int64_t> RawMapBytes(depth::v1::MapEncoding encoding, int width, int height) {
  const int64_t pixels = int64_t(width) * height;
  switch (encoding) {
    case depth::v1::MAP_ENCODING_UNSPECIFIED:
    case depth::v1::MAP_ENCODING_FLOAT32: return pixels * 4;
    case depth::v1::MAP_ENCODING_FLOAT16: return pixels * 2;
    default: return std::nullopt;
  }
}

absl::Status EncodeMap(const cv::Mat& map, depth::v1::MapEncoding encoding, float png16_scale,
                       depth::v1::Map* out) {
  if (map.type() != CV_32FC1) return absl::InternalError("EncodeMap expects CV_32FC1");
  const cv::Mat dense = map.isContinuous() ? map : map.clone();
  out->set_width(uint32_t(dense.cols));
  out->set_height(uint32_t(dense.rows));
  out->set_scale(1.0f);
  switch (encoding) {
    case depth::v1::MAP_ENCODING_UNSPECIFIED:
    case depth::v1::MAP_ENCODING_FLOAT32:
      out->set_encoding(depth::v1::MAP_ENCODING_FLOAT32);
      out->set_data(reinterpret_cast<const char*>(dense.data), dense.total() * sizeof(float));
      return absl::OkStatus();
    case depth::v1::MAP_ENCODING_FLOAT16: {
      cv::Mat half;
      dense.convertTo(half, CV_16F);
      out->set_encoding(depth::v1::MAP_ENCODING_FLOAT16);
      out->set_data(reinterpret_cast<const char*>(half.data), half.total() * 2);
      return absl::OkStatus();
    }
    case depth::v1::MAP_ENCODING_PNG16: {
      const float scale = png16_scale > 0 ? png16_scale : kDefaultPng16Scale;
      cv::Mat fixed;
      dense.convertTo(fixed, CV_16UC1, scale);  // saturating round
      std::vector<unsigned char> png;
      if (!cv::imencode(".png", fixed, png)) return absl::InternalError("PNG16 encoding failed");
      out->set_encoding(depth::v1::MAP_ENCODING_PNG16);
      out->set_scale(scale);
      out->set_data(reinterpret_cast<const char*>(png.data()), png.size());
      return absl::OkStatus();
    }
    default:
      return absl::InvalidArgumentError(
          absl::StrCat("options.encoding: unknown map encoding ", int(encoding)));
  }
}

}  // namespace depth::server
