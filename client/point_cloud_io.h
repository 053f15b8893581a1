// Point clouds to files. Blocks on file I/O only.
#ifndef DEPTH_CLIENT_POINT_CLOUD_IO_H_
#define DEPTH_CLIENT_POINT_CLOUD_IO_H_

#include <cstdint>
#include <string>

#include <opencv2/core/mat.hpp>

#include "absl/status/statusor.h"

namespace depth::client {

// Binary little-endian PLY with one vertex per pixel whose X, Y and Z are all
// finite (the valid points), in row-major order: `x y z` float, then
// `red green blue` uchar from `colors`. `points` is CV_32FC3 (a point cloud
// map); `colors` is BGR CV_8UC3 or gray CV_8UC1 of the same size. Returns the
// number of vertices. INVALID_ARGUMENT for wrong types or sizes, INTERNAL
// naming the file when it cannot be written.
absl::StatusOr<int64_t> WritePointCloudPly(const std::string& path, const cv::Mat& points,
                                           const cv::Mat& colors);

}  // namespace depth::client

#endif  // DEPTH_CLIENT_POINT_CLOUD_IO_H_
