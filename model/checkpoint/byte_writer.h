// Little-endian integer fields for the checkpoint writers (zip_writer.h,
// pickle_writer.h), the counterpart of ByteReader's reads. Pure functions.
#ifndef DEPTH_MODEL_CHECKPOINT_BYTE_WRITER_H_
#define DEPTH_MODEL_CHECKPOINT_BYTE_WRITER_H_

#include <cstdint>
#include <string>

namespace depth::model {

// The low `bytes` (<= 8) bytes of `value`, least significant first.
inline std::string LittleEndianBytes(std::uint64_t value, int bytes) {
  std::string out;
  for (int i = 0; i < bytes; ++i, value >>= 8) out.push_back(static_cast<char>(value & 0xFF));
  return out;
}

}  // namespace depth::model

#endif  // DEPTH_MODEL_CHECKPOINT_BYTE_WRITER_H_
