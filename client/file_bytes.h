// Reading a whole file, with errors that name it.
#ifndef DEPTH_CLIENT_FILE_BYTES_H_
#define DEPTH_CLIENT_FILE_BYTES_H_

#include <string>

#include "absl/status/statusor.h"

namespace depth::client {

// The file's contents. NOT_FOUND naming `path` when it is missing or unreadable.
absl::StatusOr<std::string> ReadFileBytes(const std::string& path);

}  // namespace depth::client

#endif  // DEPTH_CLIENT_FILE_BYTES_H_
