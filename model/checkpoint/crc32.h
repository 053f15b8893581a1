// CRC-32 (ISO-HDLC, the zip and zlib checksum: reflected polynomial
// 0xEDB88320, initial and final XOR 0xFFFFFFFF) by slicing eight bytes at a
// time through eight 256-entry tables. Pure function, no allocation.
#ifndef DEPTH_MODEL_CHECKPOINT_CRC32_H_
#define DEPTH_MODEL_CHECKPOINT_CRC32_H_

#include <cstdint>
#include <string_view>

namespace depth::model {

// The CRC-32 of `bytes`, continuing from `crc` (the CRC of what came before;
// 0 to start), as zlib's crc32(crc, data, size).
std::uint32_t Crc32(std::string_view bytes, std::uint32_t crc = 0);

}  // namespace depth::model

#endif  // DEPTH_MODEL_CHECKPOINT_CRC32_H_
