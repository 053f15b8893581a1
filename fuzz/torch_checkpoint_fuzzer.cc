// A malicious torch.save archive (zip + pickle): CheckpointError or tensors,
// never a crash, a hang or an executed global. Any other exception escapes
// and libFuzzer reports it, since the reader promises CheckpointError only.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "model/checkpoint/checkpoint.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    depth::model::ReadTorchCheckpointFromBuffer(
        std::string_view(reinterpret_cast<const char*>(data), size), "fuzz.pth");
  } catch (const depth::model::CheckpointError&) {
  }
  return 0;
}
