// Reading a whole file (or an image file for the wire), with errors that name it.
#ifndef DEPTH_CLIENT_FILE_BYTES_H_
#define DEPTH_CLIENT_FILE_BYTES_H_

#include <string>

#include "absl/status/statusor.h"
#include "depth/v1/depth_service.pb.h"

namespace depth::client {

// The file's contents. NOT_FOUND naming `path` when it is missing or unreadable.
absl::StatusOr<std::string> ReadFileBytes(const std::string& path);

// The file's bytes as an ENCODED image (PNG or JPEG, decoded by the server),
// which is smaller on the wire than raw pixels. NOT_FOUND naming the path.
absl::StatusOr<v1::Image> ReadEncodedImage(const std::string& path);

}  // namespace depth::client

#endif  // DEPTH_CLIENT_FILE_BYTES_H_
