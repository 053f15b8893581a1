#include "model/checkpoint/zip_archive.h"

#include <cstdint>
#include <cstdio>

#include "model/checkpoint/byte_reader.h"
#include "model/checkpoint/checkpoint_error.h"
#include "model/checkpoint/crc32.h"

namespace depth::model {
namespace {

constexpr std::uint32_t kLocalHeaderSignature = 0x04034b50;
constexpr std::uint32_t kCentralHeaderSignature = 0x02014b50;
constexpr std::string_view kEndSignature("PK\x05\x06", 4);
constexpr std::uint32_t kZip64EndSignature = 0x06064b50;
constexpr std::uint32_t kZip64LocatorSignature = 0x07064b50;
constexpr std::uint16_t kZip64ExtraId = 0x0001;
constexpr std::size_t kEndRecordSize = 22;
constexpr std::size_t kZip64LocatorSize = 20;
constexpr std::size_t kMaxCommentSize = 0xFFFF;
constexpr std::uint16_t kEncryptedFlag = 0x0001;

struct CentralDirectory {
  std::uint64_t entry_count;
  std::uint64_t size;
  std::uint64_t offset;
};

// The end-of-central-directory record sits in the last 22 + comment bytes.
std::size_t FindEndRecord(std::string_view bytes) {
  if (bytes.size() < kEndRecordSize) {
    throw CheckpointError("too short for a zip archive (" + std::to_string(bytes.size()) +
                          " bytes)");
  }
  const std::size_t last = bytes.size() - kEndRecordSize;
  const std::size_t at = bytes.rfind(kEndSignature, last);
  if (at == std::string_view::npos || last - at > kMaxCommentSize) {
    throw CheckpointError(
        "no zip end-of-central-directory record: not a zip "
        "archive, or truncated");
  }
  return at;
}

CentralDirectory ReadZip64End(std::string_view bytes, std::size_t end_record) {
  if (end_record < kZip64LocatorSize) {
    throw CheckpointError("zip64 end-of-central-directory locator missing");
  }
  ByteReader locator(bytes);
  locator.Seek(end_record - kZip64LocatorSize);
  if (locator.U32() != kZip64LocatorSignature) {
    throw CheckpointError("zip64 end-of-central-directory locator missing");
  }
  locator.U32();  // disk holding the zip64 record
  ByteReader record(bytes);
  record.Seek(locator.U64());
  if (record.U32() != kZip64EndSignature) {
    throw CheckpointError("bad zip64 end-of-central-directory record");
  }
  record.Bytes(8 + 2 + 2 + 4 + 4);  // record size, versions, disk numbers
  record.U64();                     // entries on this disk
  CentralDirectory directory;
  directory.entry_count = record.U64();
  directory.size = record.U64();
  directory.offset = record.U64();
  return directory;
}

CentralDirectory ReadCentralDirectoryLocation(std::string_view bytes) {
  const std::size_t end_record = FindEndRecord(bytes);
  ByteReader reader(bytes);
  reader.Seek(end_record + 4);
  const std::uint16_t disk = reader.U16();
  const std::uint16_t directory_disk = reader.U16();
  reader.U16();  // entries on this disk
  const std::uint16_t entry_count = reader.U16();
  const std::uint32_t size = reader.U32();
  const std::uint32_t offset = reader.U32();
  // 0xFFFF defers to the zip64 record, which this reader takes as disk 0.
  if ((disk != 0 && disk != 0xFFFF) || (directory_disk != 0 && directory_disk != 0xFFFF)) {
    throw CheckpointError("multi-disk zip archives are not supported");
  }
  // Fields at their maximum mean "see the zip64 record".
  if (entry_count == 0xFFFF || size == 0xFFFFFFFF || offset == 0xFFFFFFFF) {
    return ReadZip64End(bytes, end_record);
  }
  return {entry_count, size, offset};
}

// Central-directory sizes and offset, widened by the zip64 extra field where
// the 32-bit fields are saturated.
struct EntryLocation {
  std::uint64_t compressed_size;
  std::uint64_t uncompressed_size;
  std::uint64_t local_header_offset;
};

void ApplyZip64Extra(std::string_view extra, EntryLocation& location) {
  ByteReader reader(extra);
  while (reader.remaining() >= 4) {
    const std::uint16_t id = reader.U16();
    ByteReader field(reader.Bytes(reader.U16()));
    if (id != kZip64ExtraId) continue;
    // Present in this order, and only for the saturated fields.
    if (location.uncompressed_size == 0xFFFFFFFF) location.uncompressed_size = field.U64();
    if (location.compressed_size == 0xFFFFFFFF) location.compressed_size = field.U64();
    if (location.local_header_offset == 0xFFFFFFFF) {
      location.local_header_offset = field.U64();
    }
    return;
  }
}

std::string_view EntryData(std::string_view bytes, const std::string& name,
                           const EntryLocation& location) {
  ByteReader local(bytes);
  local.Seek(location.local_header_offset);
  if (local.U32() != kLocalHeaderSignature) {
    throw CheckpointError("zip entry \"" + name + "\" has no local header");
  }
  local.Bytes(2 + 2 + 2 + 2 + 2 + 4 + 4 + 4);  // versions .. sizes
  const std::uint16_t name_size = local.U16();
  const std::uint16_t extra_size = local.U16();
  if (local.Bytes(name_size) != name) {
    throw CheckpointError("zip entry \"" + name + "\": local header names a different file");
  }
  local.Bytes(extra_size);
  return local.Bytes(location.compressed_size);
}

void CheckCrc(const std::string& name, std::string_view data, std::uint32_t expected) {
#ifdef FUZZING_BUILD_MODE_UNSAFE_FOR_PRODUCTION
  // The libFuzzer convention: mutated inputs would stop here, never reaching
  // the parsers behind the archive.
  return;
#endif
  const std::uint32_t actual = Crc32(data);
  if (actual != expected) {
    char detail[64];
    std::snprintf(detail, sizeof(detail), "computed 0x%08x, recorded 0x%08x", actual, expected);
    throw CheckpointError("zip entry \"" + name + "\" fails its CRC-32 check (" + detail +
                          "): the file is corrupt");
  }
}

}  // namespace

ZipArchive::ZipArchive(std::string_view bytes) {
  const CentralDirectory directory = ReadCentralDirectoryLocation(bytes);
  ByteReader reader(bytes);
  reader.Seek(directory.offset);
  // Bounds the loop by the bytes present, whatever the count claims.
  ByteReader headers(reader.Bytes(directory.size));
  for (std::uint64_t i = 0; i < directory.entry_count; ++i) {
    if (headers.U32() != kCentralHeaderSignature) {
      throw CheckpointError("corrupt zip central directory at entry " + std::to_string(i));
    }
    headers.Bytes(2 + 2);  // versions
    const std::uint16_t flags = headers.U16();
    const std::uint16_t method = headers.U16();
    headers.Bytes(2 + 2);  // time, date
    const std::uint32_t crc = headers.U32();
    EntryLocation location;
    location.compressed_size = headers.U32();
    location.uncompressed_size = headers.U32();
    const std::uint16_t name_size = headers.U16();
    const std::uint16_t extra_size = headers.U16();
    const std::uint16_t comment_size = headers.U16();
    headers.Bytes(2 + 2 + 4);  // disk, internal and external attributes
    location.local_header_offset = headers.U32();
    std::string name(headers.Bytes(name_size));
    ApplyZip64Extra(headers.Bytes(extra_size), location);
    headers.Bytes(comment_size);

    if ((flags & kEncryptedFlag) != 0) {
      throw CheckpointError("zip entry \"" + name + "\" is encrypted");
    }
    if (method == 0 && location.compressed_size != location.uncompressed_size) {
      throw CheckpointError("stored zip entry \"" + name + "\" has two different sizes");
    }
    const Entry entry{EntryData(bytes, name, location), method};
    // Compressed entries are refused by Find before their contents matter.
    if (method == 0) CheckCrc(name, entry.data, crc);
    if (!entries_.emplace(name, entry).second) {
      throw CheckpointError("zip archive lists \"" + name + "\" twice");
    }
  }
}

std::vector<std::string> ZipArchive::Names() const {
  std::vector<std::string> names;
  for (const auto& [name, entry] : entries_) names.push_back(name);
  return names;
}

std::optional<std::string_view> ZipArchive::Find(const std::string& name) const {
  const auto found = entries_.find(name);
  if (found == entries_.end()) return std::nullopt;
  if (found->second.method != 0) {
    throw CheckpointError("zip entry \"" + name + "\" is compressed (method " +
                          std::to_string(found->second.method) +
                          "); torch.save archives store entries uncompressed");
  }
  return found->second.data;
}

}  // namespace depth::model
