#include "model/checkpoint/json.h"

#include <limits>
#include <unordered_set>

#include "model/checkpoint/checkpoint_error.h"

namespace depth::model {
namespace {

// Headers nest two levels deep; the limit keeps hostile input from
// exhausting the stack.
constexpr int kMaxDepth = 32;

class JsonParser {
 public:
  explicit JsonParser(std::string_view text) : text_(text) {}

  JsonValue ParseDocument() {
    JsonValue value = ParseValue(0);
    SkipWhitespace();
    if (position_ != text_.size()) Fail("trailing characters after the value");
    return value;
  }

 private:
  [[noreturn]] void Fail(const std::string& problem) const {
    throw CheckpointError("invalid JSON at byte " + std::to_string(position_) + ": " + problem);
  }

  void SkipWhitespace() {
    while (position_ < text_.size() && (text_[position_] == ' ' || text_[position_] == '\t' ||
                                        text_[position_] == '\n' || text_[position_] == '\r')) {
      ++position_;
    }
  }

  char Peek() {
    if (position_ >= text_.size()) Fail("unexpected end of text");
    return text_[position_];
  }

  void Expect(char expected) {
    if (Peek() != expected) Fail(std::string("expected '") + expected + "'");
    ++position_;
  }

  JsonValue ParseValue(int depth) {
    if (depth > kMaxDepth) Fail("nesting deeper than " + std::to_string(kMaxDepth));
    SkipWhitespace();
    const char next = Peek();
    JsonValue value;
    if (next == '{') {
      value.type = JsonValue::Type::kObject;
      ParseObject(depth, value.members);
    } else if (next == '[') {
      value.type = JsonValue::Type::kArray;
      ParseArray(depth, value.elements);
    } else if (next == '"') {
      value.type = JsonValue::Type::kString;
      value.string = ParseString();
    } else if (next >= '0' && next <= '9') {
      value.type = JsonValue::Type::kInteger;
      value.integer = ParseInteger();
    } else {
      Fail(
          "unsupported value (only objects, arrays, strings and "
          "non-negative integers occur in safetensors headers)");
    }
    return value;
  }

  void ParseObject(int depth, std::vector<JsonMember>& members) {
    Expect('{');
    SkipWhitespace();
    if (Peek() == '}') {
      ++position_;
      return;
    }
    std::unordered_set<std::string> keys;
    while (true) {
      SkipWhitespace();
      JsonMember member;
      member.key = ParseString();
      if (!keys.insert(member.key).second) {
        Fail("duplicate key \"" + member.key + "\"");
      }
      SkipWhitespace();
      Expect(':');
      member.value = ParseValue(depth + 1);
      members.push_back(std::move(member));
      SkipWhitespace();
      if (Peek() == '}') {
        ++position_;
        return;
      }
      Expect(',');
    }
  }

  void ParseArray(int depth, std::vector<JsonValue>& elements) {
    Expect('[');
    SkipWhitespace();
    if (Peek() == ']') {
      ++position_;
      return;
    }
    while (true) {
      elements.push_back(ParseValue(depth + 1));
      SkipWhitespace();
      if (Peek() == ']') {
        ++position_;
        return;
      }
      Expect(',');
    }
  }

  std::uint64_t ParseInteger() {
    if (Peek() == '0' && position_ + 1 < text_.size() && text_[position_ + 1] >= '0' &&
        text_[position_ + 1] <= '9') {
      Fail("leading zero in an integer");
    }
    std::uint64_t value = 0;
    while (position_ < text_.size() && text_[position_] >= '0' && text_[position_] <= '9') {
      const std::uint64_t digit = static_cast<std::uint64_t>(text_[position_] - '0');
      if (value > (std::numeric_limits<std::uint64_t>::max() - digit) / 10) {
        Fail("integer out of range");
      }
      value = value * 10 + digit;
      ++position_;
    }
    if (position_ < text_.size() &&
        (text_[position_] == '.' || text_[position_] == 'e' || text_[position_] == 'E')) {
      Fail("only integers are supported");
    }
    return value;
  }

  std::string ParseString() {
    Expect('"');
    std::string result;
    while (true) {
      const char c = Peek();
      ++position_;
      if (c == '"') return result;
      if (static_cast<unsigned char>(c) < 0x20) Fail("control character in a string");
      if (c != '\\') {
        result.push_back(c);
        continue;
      }
      const char escape = Peek();
      ++position_;
      switch (escape) {
        case '"': result.push_back('"'); break;
        case '\\': result.push_back('\\'); break;
        case '/': result.push_back('/'); break;
        case 'b': result.push_back('\b'); break;
        case 'f': result.push_back('\f'); break;
        case 'n': result.push_back('\n'); break;
        case 'r': result.push_back('\r'); break;
        case 't': result.push_back('\t'); break;
        case 'u': AppendUtf8(ParseCodePoint(), result); break;
        default: Fail(std::string("invalid escape \\") + escape);
      }
    }
  }

  // After "\u": one code point, combining a UTF-16 surrogate pair.
  std::uint32_t ParseCodePoint() {
    const std::uint32_t unit = ParseHex4();
    if (unit >= 0xDC00 && unit <= 0xDFFF) Fail("unpaired low surrogate");
    if (unit < 0xD800 || unit > 0xDBFF) return unit;
    if (Peek() != '\\') Fail("unpaired high surrogate");
    ++position_;
    Expect('u');
    const std::uint32_t low = ParseHex4();
    if (low < 0xDC00 || low > 0xDFFF) Fail("unpaired high surrogate");
    return 0x10000 + ((unit - 0xD800) << 10) + (low - 0xDC00);
  }

  std::uint32_t ParseHex4() {
    std::uint32_t value = 0;
    for (int i = 0; i < 4; ++i) {
      const char c = Peek();
      ++position_;
      std::uint32_t digit;
      if (c >= '0' && c <= '9') {
        digit = static_cast<std::uint32_t>(c - '0');
      } else if (c >= 'a' && c <= 'f') {
        digit = static_cast<std::uint32_t>(c - 'a' + 10);
      } else if (c >= 'A' && c <= 'F') {
        digit = static_cast<std::uint32_t>(c - 'A' + 10);
      } else {
        Fail("invalid hex digit in \\u escape");
      }
      value = value * 16 + digit;
    }
    return value;
  }

  static void AppendUtf8(std::uint32_t code_point, std::string& out) {
    if (code_point < 0x80) {
      out.push_back(static_cast<char>(code_point));
    } else if (code_point < 0x800) {
      out.push_back(static_cast<char>(0xC0 | (code_point >> 6)));
      out.push_back(static_cast<char>(0x80 | (code_point & 0x3F)));
    } else if (code_point < 0x10000) {
      out.push_back(static_cast<char>(0xE0 | (code_point >> 12)));
      out.push_back(static_cast<char>(0x80 | ((code_point >> 6) & 0x3F)));
      out.push_back(static_cast<char>(0x80 | (code_point & 0x3F)));
    } else {
      out.push_back(static_cast<char>(0xF0 | (code_point >> 18)));
      out.push_back(static_cast<char>(0x80 | ((code_point >> 12) & 0x3F)));
      out.push_back(static_cast<char>(0x80 | ((code_point >> 6) & 0x3F)));
      out.push_back(static_cast<char>(0x80 | (code_point & 0x3F)));
    }
  }

  std::string_view text_;
  std::size_t position_ = 0;
};

}  // namespace

const JsonValue* JsonValue::Find(std::string_view key) const {
  for (const JsonMember& member : members) {
    if (member.key == key) return &member.value;
  }
  return nullptr;
}

JsonValue ParseJson(std::string_view text) { return JsonParser(text).ParseDocument(); }

}  // namespace depth::model
