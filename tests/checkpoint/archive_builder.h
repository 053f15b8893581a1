// Building torch.save-like inputs byte by byte for the checkpoint tests: a
// minimal zip writer (stored entries, optional zip64 records) and pickle
// snippets for the opcodes torch.save emits.
#ifndef DEPTH_TESTS_CHECKPOINT_ARCHIVE_BUILDER_H_
#define DEPTH_TESTS_CHECKPOINT_ARCHIVE_BUILDER_H_

#include <cstdint>
#include <string>
#include <vector>

namespace depth::model::testing {

inline std::string LittleEndian(std::uint64_t value, int bytes) {
  std::string out;
  for (int i = 0; i < bytes; ++i, value >>= 8) out.push_back(static_cast<char>(value & 0xFF));
  return out;
}

struct ZipEntry {
  std::string name;
  std::string data;
  std::uint16_t method = 0;  // 0: stored
};

struct ZipOptions {
  bool zip64 = false;  // saturate the 32-bit fields and write zip64 records
  std::string comment;
};

// The zip CRC-32, bit by bit (independent of the reader's table-driven one).
inline std::uint32_t BitwiseCrc32(const std::string& data) {
  std::uint32_t crc = 0xFFFFFFFFu;
  for (const char c : data) {
    crc ^= static_cast<unsigned char>(c);
    for (int bit = 0; bit < 8; ++bit) crc = (crc >> 1) ^ ((crc & 1u) ? 0xEDB88320u : 0u);
  }
  return ~crc;
}

// CRCs in the central directory (the one the reader checks) and in the local
// headers, as torch.save writes them.
inline std::string WriteZip(const std::vector<ZipEntry>& entries, const ZipOptions& options = {}) {
  const auto u16 = [](std::uint64_t v) { return LittleEndian(v, 2); };
  const auto u32 = [](std::uint64_t v) { return LittleEndian(v, 4); };
  const auto u64 = [](std::uint64_t v) { return LittleEndian(v, 8); };
  const auto field32 = [&](std::uint64_t v) { return options.zip64 ? u32(0xFFFFFFFF) : u32(v); };
  std::string archive, directory;
  for (const ZipEntry& entry : entries) {
    const std::uint64_t offset = archive.size();
    const std::string extra = options.zip64 ? u16(1) + u16(24) + u64(entry.data.size()) +
                                                  u64(entry.data.size()) + u64(offset)
                                            : "";
    const std::uint32_t crc = BitwiseCrc32(entry.data);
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

// Pickle snippets (protocol 2 opcodes).
namespace pickle {

inline std::string Str(const std::string& text) {
  return "X" + LittleEndian(text.size(), 4) + text;
}
inline std::string Int(std::int32_t value) {
  return "J" + LittleEndian(static_cast<std::uint32_t>(value), 4);
}
inline std::string IntTuple(const std::vector<std::int64_t>& values) {
  std::string out = "(";
  for (const std::int64_t v : values)
    out += "\x8a\x08" + LittleEndian(static_cast<std::uint64_t>(v), 8);
  return out + "t";
}
inline std::string Global(const std::string& module, const std::string& name) {
  return "c" + module + "\n" + name + "\n";
}

struct TensorSpec {
  std::string storage_key = "0";
  std::string storage_type = "FloatStorage";
  std::int64_t storage_numel = 4;
  std::int64_t offset = 0;
  std::vector<std::int64_t> size = {4};
  std::vector<std::int64_t> stride = {1};
};

// _rebuild_tensor_v2(<persistent storage>, offset, size, stride, False, OrderedDict())
inline std::string Tensor(const TensorSpec& spec) {
  return Global("torch._utils", "_rebuild_tensor_v2") + "((" + Str("storage") +
         Global("torch", spec.storage_type) + Str(spec.storage_key) + Str("cpu") +
         Int(static_cast<std::int32_t>(spec.storage_numel)) + "tQ" +
         Int(static_cast<std::int32_t>(spec.offset)) + IntTuple(spec.size) + IntTuple(spec.stride) +
         "\x89" + Global("collections", "OrderedDict") + ")R" + "tR";
}

// A pickled dict of the given (key, value pickle) pairs.
inline std::string Dict(const std::vector<std::pair<std::string, std::string>>& items) {
  std::string out = "}(";
  for (const auto& [key, value] : items) out += Str(key) + value;
  return out + "u";
}

inline std::string Program(const std::string& body) { return "\x80\x02" + body + "."; }

}  // namespace pickle
}  // namespace depth::model::testing

#endif  // DEPTH_TESTS_CHECKPOINT_ARCHIVE_BUILDER_H_
