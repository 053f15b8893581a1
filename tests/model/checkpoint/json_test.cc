#include "model/checkpoint/json.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "model/checkpoint/checkpoint_error.h"

namespace depth::model {
namespace {

using ::testing::HasSubstr;

TEST(JsonTest, ParsesNestedObjectsArraysStringsAndIntegers) {
  const JsonValue value =
      ParseJson(R"( {"a": {"dtype": "F32", "shape": [2, 0, 18446744073709551615]},)"
                R"( "b": [], "c": {}} )");
  ASSERT_EQ(value.type, JsonValue::Type::kObject);
  ASSERT_EQ(value.members.size(), 3u);
  EXPECT_EQ(value.members[0].key, "a");
  const JsonValue* shape = value.members[0].value.Find("shape");
  ASSERT_NE(shape, nullptr);
  ASSERT_EQ(shape->elements.size(), 3u);
  EXPECT_EQ(shape->elements[0].integer, 2u);
  EXPECT_EQ(shape->elements[1].integer, 0u);
  EXPECT_EQ(shape->elements[2].integer, 18446744073709551615u);
  EXPECT_EQ(value.members[0].value.Find("dtype")->string, "F32");
  EXPECT_TRUE(value.Find("b")->elements.empty());
  EXPECT_TRUE(value.Find("c")->members.empty());
  EXPECT_EQ(value.Find("missing"), nullptr);
}

TEST(JsonTest, DecodesEveryEscape) {
  const JsonValue value = ParseJson(R"("q\" b\\ s\/ \b\f\n\r\t \u00e9 \u20ac \ud83d\ude00")");
  EXPECT_EQ(value.string, "q\" b\\ s/ \b\f\n\r\t \xc3\xa9 \xe2\x82\xac \xf0\x9f\x98\x80");
}

TEST(JsonTest, RejectsWhatSafetensorsNeverWrites) {
  for (const char* text : {"",
                           "{",
                           "{\"a\":1,}",
                           "[1 2]",
                           "{\"a\" 1}",
                           "-1",
                           "1.5",
                           "1e3",
                           "01",
                           "true",
                           "null",
                           "\"\\x\"",
                           "\"\\ud800\"",
                           "\"\\udc00\"",
                           "\"\\u12g4\"",
                           "\"unterminated",
                           "\"tab\tinside\"",
                           "{} {}",
                           "18446744073709551616",
                           "{\"k\":1,\"k\":2}"}) {
    EXPECT_THROW(ParseJson(text), CheckpointError) << text;
  }
}

TEST(JsonTest, ErrorsSayWhere) {
  try {
    ParseJson("{\"a\": [1, x]}");
    FAIL() << "no error";
  } catch (const CheckpointError& error) {
    EXPECT_THAT(error.what(), HasSubstr("byte 10"));
  }
}

TEST(JsonTest, LimitsNesting) {
  EXPECT_THROW(ParseJson(std::string(100000, '[')), CheckpointError);
  EXPECT_NO_THROW(ParseJson(std::string(20, '[') + std::string(20, ']')));
}

}  // namespace
}  // namespace depth::model
