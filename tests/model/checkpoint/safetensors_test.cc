// ReadSafetensors on the shared pipeline fixture (values cross-checked with a
// plain json + struct reading in Python) and on malformed files built here.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cstdint>
#include <string>

#include "model/checkpoint/checkpoint.h"
#include "model/checkpoint/read_file.h"
#include "tests/support/fixtures.h"

namespace depth::model {
namespace {

using ::testing::HasSubstr;

// A safetensors file: length prefix, header, data.
std::string Safetensors(const std::string& header, const std::string& data) {
  std::string bytes;
  std::uint64_t size = header.size();
  for (int i = 0; i < 8; ++i, size >>= 8) bytes.push_back(static_cast<char>(size & 0xFF));
  return bytes + header + data;
}

void ExpectRejected(const std::string& bytes, const std::string& message) {
  try {
    ReadSafetensorsFromBuffer(bytes, "test.safetensors");
    ADD_FAILURE() << "accepted; expected an error containing: " << message;
  } catch (const CheckpointError& error) {
    EXPECT_THAT(error.what(), HasSubstr("test.safetensors: "));
    EXPECT_THAT(error.what(), HasSubstr(message));
  }
}

TEST(SafetensorsTest, ReadsThePipelineFixture) {
  DEPTH_REQUIRE_FIXTURE(path, "pipeline_shared.safetensors");
  const SafetensorsContents contents = ReadSafetensors(path);

  EXPECT_EQ(contents.tensors.size(), 38u);
  EXPECT_EQ(contents.metadata.at("iters"), "8");
  EXPECT_EQ(contents.metadata.at("pad"), "[5, 5, 14, 14]");

  const torch::Tensor& left = contents.tensors.at("left_u8");
  EXPECT_EQ(left.scalar_type(), torch::kByte);
  EXPECT_EQ(left.sizes(), (std::vector<std::int64_t>{1, 3, 100, 150}));
  EXPECT_EQ(left[0][0][0][0].item<int>(), 202);
  EXPECT_EQ(left[0][1][0][0].item<int>(), 203);
  EXPECT_EQ(left[0][2][99][149].item<int>(), 108);

  EXPECT_FLOAT_EQ(contents.tensors.at("scale").item<float>(), -0.35543957352638245f);
  EXPECT_FLOAT_EQ(contents.tensors.at("shift").item<float>(), 3.6790876388549805f);
  const torch::Tensor& disparity = contents.tensors.at("disparity");
  EXPECT_EQ(disparity.scalar_type(), torch::kFloat);
  EXPECT_EQ(disparity.sizes(), (std::vector<std::int64_t>{1, 1, 100, 150}));
  EXPECT_FLOAT_EQ(disparity[0][0][50][75].item<float>(), 9.846806526184082f);
  EXPECT_NEAR(disparity.to(torch::kDouble).sum().item<double>(), 141506.9984178543, 1e-6);
  EXPECT_EQ(contents.tensors.at("hourglass_mono_out").sizes(),
            (std::vector<std::int64_t>{1, 8, 32, 40, 40}));
}

TEST(SafetensorsTest, ReadsEveryDtypeAndEmptyTensors) {
  const std::string data(
      "\x01\x00\x02\x00"
      "\x00\x3c"
      "\x80\x3f"
      "\x05"
      "\x00\x02",
      11);
  const SafetensorsContents contents = ReadSafetensorsFromBuffer(
      Safetensors(R"({"i16":{"dtype":"I16","shape":[2],"data_offsets":[0,4]},)"
                  R"("f16":{"dtype":"F16","shape":[],"data_offsets":[4,6]},)"
                  R"("bf16":{"dtype":"BF16","shape":[1],"data_offsets":[6,8]},)"
                  R"("u8":{"dtype":"U8","shape":[1,1],"data_offsets":[8,9]},)"
                  R"("empty":{"dtype":"F64","shape":[3,0],"data_offsets":[9,9]},)"
                  R"("bool":{"dtype":"BOOL","shape":[2],"data_offsets":[9,11]},)"
                  R"("__metadata__":{"format":"pt"}}   )",
                  data));
  EXPECT_EQ(contents.metadata.at("format"), "pt");
  EXPECT_EQ(contents.tensors.at("i16")[1].item<int>(), 2);
  EXPECT_EQ(contents.tensors.at("f16").item<float>(), 1.0f);
  EXPECT_EQ(contents.tensors.at("bf16").item<float>(), 1.0f);
  EXPECT_EQ(contents.tensors.at("u8").item<int>(), 5);
  EXPECT_EQ(contents.tensors.at("empty").sizes(), (std::vector<std::int64_t>{3, 0}));
  // A stored 2 is not a valid bool byte: it reads as true (1).
  EXPECT_EQ(contents.tensors.at("bool").to(torch::kByte)[1].item<int>(), 1);
  EXPECT_FALSE(contents.tensors.at("bool")[0].item<bool>());
}

TEST(SafetensorsTest, RejectsMalformedHeaders) {
  ExpectRejected("abc", "too short");
  ExpectRejected(std::string("\xff\xff\xff\xff\xff\xff\xff\xff{}", 10), "exceeds the file");
  ExpectRejected(Safetensors("{\"a\":", ""), "invalid JSON");
  ExpectRejected(Safetensors("[]", ""), "not a JSON object");
  ExpectRejected(Safetensors(R"({"a":{"dtype":"F8","shape":[],"data_offsets":[0,1]}})", "x"),
                 "unsupported dtype \"F8\"");
  ExpectRejected(Safetensors(R"({"a":{"dtype":"U8","shape":[1]}})", "x"),
                 "dtype, shape and data_offsets");
  ExpectRejected(Safetensors(R"({"a":{"dtype":"U8","shape":[1],"data_offsets":[1,0]}})", "x"),
                 "begin <= end");
  ExpectRejected(Safetensors(R"({"__metadata__":{"n":1}})", ""), "not a string");
}

TEST(SafetensorsTest, AcceptsAnEmptyFile) {
  const SafetensorsContents contents = ReadSafetensorsFromBuffer(Safetensors("{}", ""));
  EXPECT_TRUE(contents.tensors.empty());
  EXPECT_TRUE(contents.metadata.empty());
}

TEST(SafetensorsTest, RejectsInconsistentOffsets) {
  ExpectRejected(Safetensors(R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,4]}})",
                             std::string(4, '\0')),
                 "spans 4 bytes but its dtype and shape need 8");
  ExpectRejected(Safetensors(R"({"a":{"dtype":"U8","shape":[2],"data_offsets":[0,2]},)"
                             R"("b":{"dtype":"U8","shape":[2],"data_offsets":[1,3]}})",
                             "abc"),
                 "must not overlap");
  ExpectRejected(Safetensors(R"({"a":{"dtype":"U8","shape":[1],"data_offsets":[1,2]}})", "ab"),
                 "leave gaps");
  ExpectRejected(Safetensors(R"({"a":{"dtype":"U8","shape":[4],"data_offsets":[0,4]}})", "ab"),
                 "data buffer has 2");
  ExpectRejected(Safetensors(R"({"a":{"dtype":"U8","shape":[1],"data_offsets":[0,1]}})", "ab"),
                 "data buffer has 2");
  ExpectRejected(Safetensors(R"({"a":{"dtype":"F64","shape":[4294967296,4294967296],)"
                             R"("data_offsets":[0,0]}})",
                             ""),
                 "overflows");
}

TEST(SafetensorsTest, RejectsATruncatedFixture) {
  DEPTH_REQUIRE_FIXTURE(path, "pipeline_shared.safetensors");
  const std::string bytes = ReadFileBytes(path);
  ExpectRejected(bytes.substr(0, bytes.size() - 1), "data buffer has");
  ExpectRejected(bytes.substr(0, 1000), "exceeds the file");
}

}  // namespace
}  // namespace depth::model
