#include "model/checkpoint/zip_writer.h"

#include "model/checkpoint/byte_writer.h"
#include "model/checkpoint/crc32.h"

namespace depth::model {

std::string WriteZip(const std::vector<ZipWriterEntry>& entries,
                     const ZipWriterOptions& options) {
  const auto u16 = [](std::uint64_t v) { return LittleEndianBytes(v, 2); };
  const auto u32 = [](std::uint64_t v) { return LittleEndianBytes(v, 4); };
  const auto u64 = [](std::uint64_t v) { return LittleEndianBytes(v, 8); };
  const auto field32 = [&](std::uint64_t v) { return options.zip64 ? u32(0xFFFFFFFF) : u32(v); };
  std::string archive, directory;
  for (const ZipWriterEntry& entry : entries) {
    const std::uint64_t offset = archive.size();
    const std::string extra = options.zip64 ? u16(1) + u16(24) + u64(entry.data.size()) +
                                                  u64(entry.data.size()) + u64(offset)
                                            : "";
    const std::uint32_t crc = Crc32(entry.data);
    archive += u32(0x04034b50) + u16(45) + u16(0) + u16(entry.method) + u16(0) + u16(0) + u32(crc) +
               u32(entry.data.size()) + u32(entry.data.size()) + u16(entry.name.size()) + u16(0) +
               entry.name + entry.data;
    directory += u32(0x02014b50) + u16(45) + u16(45) + u16(0) + u16(entry.method) + u16(0) +
                 u16(0) + u32(crc) + field32(entry.data.size()) + field32(entry.data.size()) +
                 u16(entry.name.size()) + u16(extra.size()) + u16(0) + u16(0) + u16(0) + u32(0) +
                 field32(offset) + entry.name + extra;
  }
  const std::uint64_t directory_offset = archive.size();
  archive += directory;
  if (options.zip64) {
    const std::uint64_t record_offset = archive.size();
    archive += u32(0x06064b50) + u64(44) + u16(45) + u16(45) + u32(0) + u32(0) +
               u64(entries.size()) + u64(entries.size()) + u64(directory.size()) +
               u64(directory_offset);
    archive += u32(0x07064b50) + u32(0) + u64(record_offset) + u32(1);
    archive += u32(0x06054b50) + u16(0) + u16(0) + u16(0xFFFF) + u16(0xFFFF) + u32(0xFFFFFFFF) +
               u32(0xFFFFFFFF);
  } else {
    archive += u32(0x06054b50) + u16(0) + u16(0) + u16(entries.size()) + u16(entries.size()) +
               u32(directory.size()) + u32(directory_offset);
  }
  return archive + u16(options.comment.size()) + options.comment;
}

}  // namespace depth::model
