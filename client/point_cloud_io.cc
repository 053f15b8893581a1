#include "client/point_cloud_io.h"

#include <cmath>
#include <cstring>
#include <fstream>
#include <vector>

#include "absl/strings/str_cat.h"

namespace depth::client {
namespace {

// x y z float32 then r g b uint8, packed, as the header declares.
constexpr size_t kVertexBytes = 3 * sizeof(float) + 3;

void AppendFloatLittleEndian(float value, std::vector<char>& out) {
  uint32_t bits = 0;
  std::memcpy(&bits, &value, sizeof(bits));
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<char>((bits >> (8 * i)) & 0xff));
}

}  // namespace

absl::StatusOr<int64_t> WritePointCloudPly(const std::string& path, const cv::Mat& points,
                                           const cv::Mat& colors) {
  if (points.type() != CV_32FC3) {
    return absl::InvalidArgumentError("point cloud: expected a CV_32FC3 map");
  }
  if ((colors.type() != CV_8UC3 && colors.type() != CV_8UC1) || colors.size() != points.size()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "point cloud colours: expected an 8-bit BGR or gray image of ", points.cols, "x",
        points.rows, ", got ", colors.cols, "x", colors.rows));
  }
  std::vector<char> body;
  body.reserve(points.total() * kVertexBytes);
  int64_t vertices = 0;
  for (int y = 0; y < points.rows; ++y) {
    const cv::Vec3f* p = points.ptr<cv::Vec3f>(y);
    for (int x = 0; x < points.cols; ++x) {
      if (!std::isfinite(p[x][0]) || !std::isfinite(p[x][1]) || !std::isfinite(p[x][2])) continue;
      for (int c = 0; c < 3; ++c) AppendFloatLittleEndian(p[x][c], body);
      if (colors.channels() == 3) {
        const cv::Vec3b bgr = colors.at<cv::Vec3b>(y, x);
        body.insert(body.end(), {static_cast<char>(bgr[2]), static_cast<char>(bgr[1]),
                                 static_cast<char>(bgr[0])});
      } else {
        body.insert(body.end(), 3, static_cast<char>(colors.at<uint8_t>(y, x)));
      }
      ++vertices;
    }
  }
  const std::string header = absl::StrCat(
      "ply\nformat binary_little_endian 1.0\nelement vertex ", vertices,
      "\nproperty float x\nproperty float y\nproperty float z\n"
      "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n");
  std::ofstream file(path, std::ios::binary);
  file.write(header.data(), static_cast<std::streamsize>(header.size()));
  file.write(body.data(), static_cast<std::streamsize>(body.size()));
  if (!file) return absl::InternalError(absl::StrCat("cannot write ", path));
  return vertices;
}

}  // namespace depth::client
