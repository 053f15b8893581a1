// ReadSafetensors: an 8-byte little-endian header length, a JSON header
// {"name": {"dtype", "shape", "data_offsets": [begin, end]}, "__metadata__":
// {string: string}}, then the data buffer that the offsets index.
#include <algorithm>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "model/checkpoint/byte_reader.h"
#include "model/checkpoint/checkpoint.h"
#include "model/checkpoint/json.h"
#include "model/checkpoint/read_file.h"
#include "model/checkpoint/tensor_bytes.h"

namespace depth::model {
namespace {

struct TensorEntry {
  std::string name;
  torch::ScalarType dtype;
  std::vector<std::int64_t> shape;
  std::uint64_t begin;
  std::uint64_t end;
};

torch::ScalarType ParseDtype(const std::string& name, const std::string& tensor) {
  static const std::pair<const char*, torch::ScalarType> kDtypes[] = {
      {"F64", torch::kDouble},    {"F32", torch::kFloat}, {"F16", torch::kHalf},
      {"BF16", torch::kBFloat16}, {"I64", torch::kLong},  {"I32", torch::kInt},
      {"I16", torch::kShort},     {"I8", torch::kChar},   {"U8", torch::kByte},
      {"BOOL", torch::kBool},
  };
  for (const auto& [label, dtype] : kDtypes) {
    if (name == label) return dtype;
  }
  throw CheckpointError("tensor \"" + tensor + "\" has unsupported dtype \"" + name + "\"");
}

const JsonValue& Field(const JsonValue& object, const char* key, JsonValue::Type type,
                       const std::string& tensor) {
  const JsonValue* value = object.Find(key);
  if (value == nullptr || value->type != type) {
    throw CheckpointError("tensor \"" + tensor + "\" lacks a valid \"" + key + "\" field");
  }
  return *value;
}

TensorEntry ParseEntry(const JsonMember& member) {
  const std::string& name = member.key;
  const JsonValue& info = member.value;
  if (info.type != JsonValue::Type::kObject || info.members.size() != 3) {
    throw CheckpointError("tensor \"" + name +
                          "\" must be an object of dtype, shape and data_offsets");
  }
  TensorEntry entry;
  entry.name = name;
  entry.dtype = ParseDtype(Field(info, "dtype", JsonValue::Type::kString, name).string, name);
  for (const JsonValue& dim : Field(info, "shape", JsonValue::Type::kArray, name).elements) {
    if (dim.type != JsonValue::Type::kInteger ||
        dim.integer > static_cast<std::uint64_t>(INT64_MAX)) {
      throw CheckpointError("tensor \"" + name + "\" has an invalid shape");
    }
    entry.shape.push_back(static_cast<std::int64_t>(dim.integer));
  }
  const auto& offsets = Field(info, "data_offsets", JsonValue::Type::kArray, name).elements;
  if (offsets.size() != 2 || offsets[0].type != JsonValue::Type::kInteger ||
      offsets[1].type != JsonValue::Type::kInteger || offsets[0].integer > offsets[1].integer) {
    throw CheckpointError("tensor \"" + name +
                          "\" needs data_offsets [begin, end] with begin <= end");
  }
  entry.begin = offsets[0].integer;
  entry.end = offsets[1].integer;
  const std::int64_t size = ByteSize(entry.shape, entry.dtype);
  if (entry.end - entry.begin != static_cast<std::uint64_t>(size)) {
    throw CheckpointError("tensor \"" + name + "\" spans " +
                          std::to_string(entry.end - entry.begin) +
                          " bytes but its dtype and shape need " + std::to_string(size));
  }
  return entry;
}

std::map<std::string, std::string> ParseMetadata(const JsonValue& metadata) {
  if (metadata.type != JsonValue::Type::kObject) {
    throw CheckpointError("__metadata__ must be an object");
  }
  std::map<std::string, std::string> result;
  for (const JsonMember& member : metadata.members) {
    if (member.value.type != JsonValue::Type::kString) {
      throw CheckpointError("__metadata__ value of \"" + member.key + "\" is not a string");
    }
    result.emplace(member.key, member.value.string);
  }
  return result;
}

// Like the format's reference implementation, requires the tensors to tile the
// data buffer exactly: no overlap, no gap, nothing past its end.
void CheckTiling(std::vector<const TensorEntry*> entries, std::uint64_t data_size) {
  std::sort(entries.begin(), entries.end(), [](const auto* a, const auto* b) {
    return std::make_pair(a->begin, a->end) < std::make_pair(b->begin, b->end);
  });
  std::uint64_t covered = 0;
  for (const TensorEntry* entry : entries) {
    if (entry->begin != covered) {
      throw CheckpointError("tensor \"" + entry->name + "\" starts at byte " +
                            std::to_string(entry->begin) +
                            " of the data but the previous tensor ends at " +
                            std::to_string(covered) + " (tensors must not overlap or leave gaps)");
    }
    covered = entry->end;
  }
  if (covered != data_size) {
    throw CheckpointError("tensors cover " + std::to_string(covered) +
                          " bytes but the data buffer has " + std::to_string(data_size));
  }
}

SafetensorsContents ParseSafetensors(std::string_view bytes) {
  ByteReader reader(bytes);
  if (reader.remaining() < 8) {
    throw CheckpointError("too short for a safetensors file (" + std::to_string(bytes.size()) +
                          " bytes)");
  }
  const std::uint64_t header_size = reader.U64();
  if (header_size > reader.remaining()) {
    throw CheckpointError("header length " + std::to_string(header_size) + " exceeds the file (" +
                          std::to_string(bytes.size()) +
                          " bytes): not a safetensors file, or truncated");
  }
  const JsonValue header = ParseJson(reader.Bytes(header_size));
  const std::string_view data = reader.Bytes(reader.remaining());
  if (header.type != JsonValue::Type::kObject) {
    throw CheckpointError("header is not a JSON object");
  }

  SafetensorsContents contents;
  std::vector<TensorEntry> entries;
  for (const JsonMember& member : header.members) {
    if (member.key == "__metadata__") {
      contents.metadata = ParseMetadata(member.value);
    } else {
      entries.push_back(ParseEntry(member));
    }
  }
  std::vector<const TensorEntry*> views;
  for (const TensorEntry& entry : entries) views.push_back(&entry);
  CheckTiling(std::move(views), data.size());

  for (const TensorEntry& entry : entries) {
    contents.tensors.emplace(
        entry.name, TensorFromBytes(data.substr(entry.begin, entry.end - entry.begin), entry.dtype,
                                    entry.shape));
  }
  return contents;
}

}  // namespace

SafetensorsContents ReadSafetensorsFromBuffer(std::string_view bytes, const std::string& name) {
  return WithInputName(name, [&] { return ParseSafetensors(bytes); });
}

SafetensorsContents ReadSafetensors(const std::string& path) {
  return ReadSafetensorsFromBuffer(ReadFileBytes(path), path);
}

}  // namespace depth::model
