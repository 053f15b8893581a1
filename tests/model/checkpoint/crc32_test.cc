#include "model/checkpoint/crc32.h"

#include <string>

#include <gtest/gtest.h>

namespace depth::model {
namespace {

// The zip CRC-32, bit by bit: the definition the table-driven one must match.
std::uint32_t BitwiseCrc32(const std::string& data) {
  std::uint32_t crc = 0xFFFFFFFFu;
  for (const char c : data) {
    crc ^= static_cast<unsigned char>(c);
    for (int bit = 0; bit < 8; ++bit) crc = (crc >> 1) ^ ((crc & 1u) ? 0xEDB88320u : 0u);
  }
  return ~crc;
}

TEST(Crc32Test, StandardCheckValue) {
  EXPECT_EQ(Crc32(""), 0u);
  EXPECT_EQ(Crc32("123456789"), 0xCBF43926u);
}

TEST(Crc32Test, MatchesTheBitwiseDefinitionAtEveryLengthAndAlignment) {
  std::string data;
  for (int i = 0; i < 300; ++i) data.push_back(static_cast<char>(i * 7919 >> 3));
  for (std::size_t start = 0; start < 9; ++start) {
    for (std::size_t size = 0; start + size <= data.size(); size += 13) {
      const std::string piece = data.substr(start, size);
      EXPECT_EQ(Crc32(piece), BitwiseCrc32(piece)) << start << " " << size;
    }
  }
}

TEST(Crc32Test, ContinuesAcrossChunks) {
  const std::string data = "a checkpoint read in two pieces";
  EXPECT_EQ(Crc32(data.substr(11), Crc32(data.substr(0, 11))), Crc32(data));
}

}  // namespace
}  // namespace depth::model
