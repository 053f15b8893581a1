#include "client/file_bytes.h"

#include <fstream>
#include <sstream>

#include "absl/strings/str_cat.h"

namespace depth::client {

absl::StatusOr<std::string> ReadFileBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat("cannot read file ", path));
  std::ostringstream bytes;
  bytes << in.rdbuf();
  if (in.bad()) return absl::NotFoundError(absl::StrCat("cannot read file ", path));
  return bytes.str();
}

absl::StatusOr<v1::Image> ReadEncodedImage(const std::string& path) {
  absl::StatusOr<std::string> bytes = ReadFileBytes(path);
  if (!bytes.ok()) return bytes.status();
  v1::Image out;
  out.set_format(v1::PIXEL_FORMAT_ENCODED);
  out.set_data(*std::move(bytes));
  return out;
}

}  // namespace depth::client
