// A matrix's rows copied tightly packed (no row padding) into a byte string:
// the layout of every raw payload of the API.
#ifndef DEPTH_PROTO_WIRE_PACKED_BYTES_H_
#define DEPTH_PROTO_WIRE_PACKED_BYTES_H_

#include <cstring>
#include <string>

#include <opencv2/core/mat.hpp>

namespace depth::wire {

inline std::string PackedBytes(const cv::Mat& m) {
  const size_t row_bytes = m.cols * m.elemSize();
  std::string bytes(row_bytes * m.rows, '\0');
  for (int y = 0; y < m.rows; ++y) std::memcpy(bytes.data() + y * row_bytes, m.ptr(y), row_bytes);
  return bytes;
}

}  // namespace depth::wire

#endif  // DEPTH_PROTO_WIRE_PACKED_BYTES_H_
