#include "model/checkpoint/pickle_writer.h"

#include "model/checkpoint/byte_writer.h"

namespace depth::model::pickle {

std::string Str(const std::string& text) { return "X" + LittleEndianBytes(text.size(), 4) + text; }

std::string Int(std::int32_t value) {
  return "J" + LittleEndianBytes(static_cast<std::uint32_t>(value), 4);
}

std::string IntTuple(const std::vector<std::int64_t>& values) {
  std::string out = "(";
  for (const std::int64_t v : values) {
    out += "\x8a\x08" + LittleEndianBytes(static_cast<std::uint64_t>(v), 8);
  }
  return out + "t";
}

std::string Global(const std::string& module, const std::string& name) {
  return "c" + module + "\n" + name + "\n";
}

std::string Tensor(const TensorSpec& spec) {
  return Global("torch._utils", "_rebuild_tensor_v2") + "((" + Str("storage") +
         Global("torch", spec.storage_type) + Str(spec.storage_key) + Str("cpu") +
         Int(static_cast<std::int32_t>(spec.storage_numel)) + "tQ" +
         Int(static_cast<std::int32_t>(spec.offset)) + IntTuple(spec.size) + IntTuple(spec.stride) +
         "\x89" + Global("collections", "OrderedDict") + ")R" + "tR";
}

std::string Dict(const std::vector<std::pair<std::string, std::string>>& items) {
  std::string out = "}(";
  for (const auto& [key, value] : items) out += Str(key) + value;
  return out + "u";
}

std::string Program(const std::string& body) { return "\x80\x02" + body + "."; }

}  // namespace depth::model::pickle
