// A malicious .safetensors file: CheckpointError or tensors, never a crash.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "model/checkpoint/checkpoint.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    depth::model::ReadSafetensorsFromBuffer(
        std::string_view(reinterpret_cast<const char*>(data), size), "fuzz.safetensors");
  } catch (const depth::model::CheckpointError&) {
  }
  return 0;
}
