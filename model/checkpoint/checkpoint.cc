// ReadCheckpoint: picks the reader by the file's leading bytes.
#include "model/checkpoint/checkpoint.h"

#include <string>

#include "model/checkpoint/read_file.h"

namespace depth::model {
namespace {

constexpr std::string_view kZipMagic("PK\x03\x04", 4);
// Pre-1.6 torch.save output is a bare pickle stream, starting with PROTO 2.
constexpr std::string_view kLegacyTorchMagic("\x80\x02", 2);
// A safetensors file is an 8-byte header length, then the JSON header.
constexpr std::size_t kSafetensorsHeaderStart = 8;

}  // namespace

NamedTensors ReadCheckpoint(const std::string& path) {
  const std::string bytes = ReadFileBytes(path);
  if (bytes.compare(0, kZipMagic.size(), kZipMagic) == 0) {
    return ReadTorchCheckpointFromBuffer(bytes, path);
  }
  if (bytes.size() > kSafetensorsHeaderStart && bytes[kSafetensorsHeaderStart] == '{') {
    return ReadSafetensorsFromBuffer(bytes, path).tensors;
  }
  if (bytes.compare(0, kLegacyTorchMagic.size(), kLegacyTorchMagic) == 0) {
    throw CheckpointError(path +
                          ": legacy (pre-1.6) torch.save format; re-save it "
                          "with a current PyTorch");
  }
  throw CheckpointError(path + ": neither a torch.save zip archive nor a safetensors file");
}

}  // namespace depth::model
