#include "model/checkpoint/read_file.h"

#include <cerrno>
#include <cstring>
#include <fstream>

#include "model/checkpoint/checkpoint_error.h"

namespace depth::model {

std::string ReadFileBytes(const std::string& path) {
  std::ifstream file(path, std::ios::binary | std::ios::ate);
  if (!file) {
    throw CheckpointError(path + ": cannot open (" + std::strerror(errno) + ")");
  }
  const std::streamoff size = file.tellg();
  if (size < 0) throw CheckpointError(path + ": cannot determine its size");
  std::string bytes(static_cast<std::size_t>(size), '\0');
  if (!file.seekg(0) || !file.read(bytes.data(), size)) {
    throw CheckpointError(path + ": read failed");
  }
  return bytes;
}

}  // namespace depth::model
