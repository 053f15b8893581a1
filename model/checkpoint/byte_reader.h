// Bounds-checked sequential reads from an untrusted byte buffer. Every parser
// in model/checkpoint reads through it, so malformed input raises
// CheckpointError instead of reading past the end.
#ifndef DEPTH_MODEL_CHECKPOINT_BYTE_READER_H_
#define DEPTH_MODEL_CHECKPOINT_BYTE_READER_H_

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "model/checkpoint/checkpoint_error.h"

namespace depth::model {

class ByteReader {
 public:
  explicit ByteReader(std::string_view bytes) : bytes_(bytes) {}

  std::size_t position() const { return position_; }
  std::size_t remaining() const { return bytes_.size() - position_; }
  bool AtEnd() const { return position_ == bytes_.size(); }

  void Seek(std::uint64_t position) {
    if (position > bytes_.size()) {
      throw CheckpointError("offset " + std::to_string(position) +
                            " is past the end of the data (" + std::to_string(bytes_.size()) +
                            " bytes)");
    }
    position_ = static_cast<std::size_t>(position);
  }

  std::string_view Bytes(std::uint64_t count) {
    if (count > remaining()) {
      throw CheckpointError("truncated data: " + std::to_string(count) +
                            " bytes needed at offset " + std::to_string(position_) + ", " +
                            std::to_string(remaining()) + " left");
    }
    const std::string_view result = bytes_.substr(position_, static_cast<std::size_t>(count));
    position_ += result.size();
    return result;
  }

  // Up to and excluding the next '\n', which is consumed.
  std::string_view Line() {
    const std::size_t end = bytes_.find('\n', position_);
    if (end == std::string_view::npos) {
      throw CheckpointError("truncated data: unterminated line at offset " +
                            std::to_string(position_));
    }
    const std::string_view line = bytes_.substr(position_, end - position_);
    position_ = end + 1;
    return line;
  }

  std::uint8_t U8() { return static_cast<std::uint8_t>(Bytes(1)[0]); }
  std::uint16_t U16() { return static_cast<std::uint16_t>(LittleEndian(2)); }
  std::uint32_t U32() { return static_cast<std::uint32_t>(LittleEndian(4)); }
  std::uint64_t U64() { return LittleEndian(8); }

  // The unsigned little-endian integer of `count` <= 8 bytes.
  std::uint64_t LittleEndian(std::size_t count) {
    const std::string_view bytes = Bytes(count);
    std::uint64_t value = 0;
    for (std::size_t i = count; i-- > 0;) {
      value = (value << 8) | static_cast<std::uint8_t>(bytes[i]);
    }
    return value;
  }

  std::uint64_t BigEndian(std::size_t count) {
    const std::string_view bytes = Bytes(count);
    std::uint64_t value = 0;
    for (const char byte : bytes) {
      value = (value << 8) | static_cast<std::uint8_t>(byte);
    }
    return value;
  }

 private:
  std::string_view bytes_;
  std::size_t position_ = 0;
};

}  // namespace depth::model

#endif  // DEPTH_MODEL_CHECKPOINT_BYTE_READER_H_
