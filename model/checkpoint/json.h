// A strict parser for the JSON subset of safetensors headers: objects,
// arrays, strings (with every JSON escape) and non-negative integers. Anything
// else (numbers with a sign, fraction or exponent, true/false/null, trailing
// garbage, duplicate keys) is rejected rather than guessed at.
#ifndef DEPTH_MODEL_CHECKPOINT_JSON_H_
#define DEPTH_MODEL_CHECKPOINT_JSON_H_

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace depth::model {

struct JsonMember;

struct JsonValue {
  enum class Type { kObject, kArray, kString, kInteger };

  Type type = Type::kObject;
  std::vector<JsonMember> members;  // kObject, in document order
  std::vector<JsonValue> elements;  // kArray
  std::string string;               // kString, decoded to UTF-8
  std::uint64_t integer = 0;        // kInteger

  // The member named `key` of an object, or nullptr.
  const JsonValue* Find(std::string_view key) const;
};

struct JsonMember {
  std::string key;
  JsonValue value;
};

// Parses one JSON document (surrounding whitespace allowed); throws
// CheckpointError naming the byte offset of the first problem.
JsonValue ParseJson(std::string_view text);

}  // namespace depth::model

#endif  // DEPTH_MODEL_CHECKPOINT_JSON_H_
