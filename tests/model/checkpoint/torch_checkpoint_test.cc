// ReadTorchCheckpoint and ReadCheckpoint on the shared fixtures (values
// cross-checked with torch.load in Python) and on archives built here.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>

#include "model/checkpoint/byte_writer.h"
#include "model/checkpoint/checkpoint.h"
#include "model/checkpoint/crc32.h"
#include "model/checkpoint/pickle_writer.h"
#include "model/checkpoint/read_file.h"
#include "model/checkpoint/zip_archive.h"
#include "model/checkpoint/zip_writer.h"
#include "tests/support/fixtures.h"

namespace depth::model {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;
using namespace std::string_literals;

// Little-endian float32 bytes of 0, 1, 2, ...
std::string FloatRecord(int count) {
  std::string bytes(static_cast<std::size_t>(count) * 4, '\0');
  for (int i = 0; i < count; ++i) {
    const float value = static_cast<float>(i);
    std::memcpy(&bytes[static_cast<std::size_t>(i) * 4], &value, 4);
  }
  return bytes;
}

// Offset of an entry's contents in an archive written by torch.save.
std::size_t EntryOffset(const std::string& archive, const std::string& name) {
  const std::string_view contents = *ZipArchive(archive).Find(name);
  return static_cast<std::size_t>(contents.data() - archive.data());
}

// Writes the CRC-32 of an entry's (edited) contents into its central
// directory header (32-bit fields: the fixture's small entries).
void RecordCrc(std::string& archive, const std::string& name) {
  const auto field = [&archive](std::size_t at, int bytes) {
    std::size_t value = 0;
    for (int i = bytes - 1; i >= 0; --i) {
      value = value << 8 | static_cast<unsigned char>(archive[at + i]);
    }
    return value;
  };
  for (std::size_t at = archive.find("PK\x01\x02"); at != std::string::npos;
       at = archive.find("PK\x01\x02", at + 4)) {
    if (archive.compare(at + 46, field(at + 28, 2), name) != 0) continue;
    const std::size_t local = field(at + 42, 4);
    const std::size_t data = local + 30 + field(local + 26, 2) + field(local + 28, 2);
    const std::uint32_t crc = Crc32(archive.substr(data, field(at + 20, 4)));
    archive.replace(at + 16, 4, LittleEndianBytes(crc, 4));
    return;
  }
  FAIL() << name << " is not in the central directory";
}

// A torch.save-like archive "ckpt/" around `body`, with storage "0" holding
// four floats 0..3 unless `records` says otherwise.
std::string Archive(const std::string& body,
                    std::vector<ZipWriterEntry> records = {{"ckpt/data/0", FloatRecord(4)}}) {
  records.insert(records.begin(), {"ckpt/data.pkl", pickle::Program(body)});
  records.push_back({"ckpt/version", "3\n"});
  return WriteZip(records);
}

void ExpectRejected(const std::string& bytes, const std::string& message) {
  try {
    ReadTorchCheckpointFromBuffer(bytes, "test.pth");
    ADD_FAILURE() << "accepted; expected an error containing: " << message;
  } catch (const CheckpointError& error) {
    EXPECT_THAT(error.what(), StartsWith("test.pth: "));
    EXPECT_THAT(error.what(), HasSubstr(message));
  }
}

std::string WriteTempFile(const std::string& name, const std::string& bytes) {
  const std::string path = ::testing::TempDir() + name;
  std::ofstream(path, std::ios::binary) << bytes;
  return path;
}

TEST(TorchCheckpointTest, ReadsTheStereoAnywhereFixture) {
  DEPTH_REQUIRE_FIXTURE(path, "stereoanywhere_seeded.pth");
  const NamedTensors tensors = ReadTorchCheckpoint(path);
  ASSERT_EQ(tensors.size(), 390u);
  for (const auto& [name, tensor] : tensors) EXPECT_THAT(name, StartsWith("module.")) << name;

  const torch::Tensor& conv = tensors.at("module.cnet.conv1.weight");
  EXPECT_EQ(conv.scalar_type(), torch::kFloat);
  EXPECT_EQ(conv.sizes(), (std::vector<std::int64_t>{64, 3, 7, 7}));
  EXPECT_FLOAT_EQ(conv[1][2][0][1].item<float>(), 0.05602825805544853f);
  EXPECT_NEAR(conv.to(torch::kDouble).sum().item<double>(), -3.4829943113045374, 1e-9);
  const torch::Tensor& mean = tensors.at("module.cnet.layer1.1.norm1.running_mean");
  EXPECT_FLOAT_EQ(mean[5].item<float>(), -0.11002188175916672f);
  const torch::Tensor& bias = tensors.at("module.update_block.mask.2.bias");
  EXPECT_EQ(bias.sizes(), (std::vector<std::int64_t>{144}));
  EXPECT_NEAR(bias.to(torch::kDouble).sum().item<double>(), -0.46319593489170074, 1e-9);
  const torch::Tensor& tracked = tensors.at("module.cnet.norm1.num_batches_tracked");
  EXPECT_EQ(tracked.scalar_type(), torch::kLong);
  EXPECT_EQ(tracked.dim(), 0);
  EXPECT_EQ(tracked.item<std::int64_t>(), 0);
}

TEST(TorchCheckpointTest, ReadsTheFloat16DepthAnythingFixture) {
  DEPTH_REQUIRE_FIXTURE(path, "depth_anything_v2_vits_seeded.pth");
  const NamedTensors tensors = ReadTorchCheckpoint(path);
  ASSERT_EQ(tensors.size(), 239u);
  for (const auto& [name, tensor] : tensors) EXPECT_EQ(tensor.scalar_type(), torch::kHalf) << name;
  const torch::Tensor& pos_embed = tensors.at("pretrained.pos_embed");
  EXPECT_EQ(pos_embed.sizes(), (std::vector<std::int64_t>{1, 1370, 384}));
  EXPECT_EQ(pos_embed[0][100][7].item<float>(), -0.00939178466796875f);
  EXPECT_NEAR(pos_embed.to(torch::kDouble).sum().item<double>(), -7.359826922416687, 1e-9);
  const torch::Tensor& qkv = tensors.at("pretrained.blocks.0.attn.qkv.weight");
  EXPECT_EQ(qkv.sizes(), (std::vector<std::int64_t>{1152, 384}));
  EXPECT_EQ(qkv[3][5].item<float>(), 0.009368896484375f);
  EXPECT_NEAR(qkv.to(torch::kDouble).sum().item<double>(), 10.290498197078705, 1e-9);
}

TEST(TorchCheckpointTest, ReadCheckpointDispatchesOnTheMagic) {
  DEPTH_REQUIRE_FIXTURE(pth, "depth_anything_v2_vits_seeded.pth");
  DEPTH_REQUIRE_FIXTURE(safetensors, "pipeline_shared.safetensors");
  EXPECT_EQ(ReadCheckpoint(pth).size(), 239u);
  EXPECT_EQ(ReadCheckpoint(safetensors).size(), 38u);
  EXPECT_THAT([&] { ReadCheckpoint(WriteTempFile("garbage.bin", "no weights in here")); },
              ::testing::ThrowsMessage<CheckpointError>(HasSubstr("neither a torch.save")));
  EXPECT_THAT([&] { ReadCheckpoint(WriteTempFile("legacy.pt", "\x80\x02\x8a\x0a")); },
              ::testing::ThrowsMessage<CheckpointError>(HasSubstr("legacy")));
  EXPECT_THAT([&] { ReadCheckpoint(::testing::TempDir() + "does-not-exist.pth"); },
              ::testing::ThrowsMessage<CheckpointError>(HasSubstr("cannot open")));
}

TEST(TorchCheckpointTest, PointsTorchScriptArchivesToTheJit) {
  DEPTH_REQUIRE_FIXTURE(path, "tiny_vfm.torchscript.pt");
  EXPECT_THAT([&] { ReadCheckpoint(path); },
              ::testing::ThrowsMessage<CheckpointError>(HasSubstr("torch::jit::load")));
}

TEST(TorchCheckpointTest, UnwrapsAndFlattensDicts) {
  pickle::TensorSpec half;
  half.size = {2};
  half.offset = 2;
  // {'model': {'a': <0..3>, 'sub': {'b': <2, 3>}, 'step': 7}, 'epoch': 3}
  const NamedTensors tensors = ReadTorchCheckpointFromBuffer(Archive(
      pickle::Dict({{"model", pickle::Dict({{"a", pickle::Tensor({})},
                                            {"sub", pickle::Dict({{"b", pickle::Tensor(half)}})},
                                            {"step", pickle::Int(7)}})},
                    {"epoch", pickle::Int(3)}})));
  ASSERT_EQ(tensors.size(), 2u);
  EXPECT_TRUE(tensors.at("a").equal(torch::arange(4).to(torch::kFloat)));
  EXPECT_TRUE(tensors.at("sub.b").equal(torch::tensor({2.0f, 3.0f})));
  // Both views share the one storage record, as in torch.load.
  EXPECT_EQ(tensors.at("a").data_ptr<float>() + 2, tensors.at("sub.b").data_ptr<float>());
}

TEST(TorchCheckpointTest, HonoursABigEndianByteorderRecord) {
  const NamedTensors tensors = ReadTorchCheckpointFromBuffer(Archive(
      pickle::Dict({{"w", pickle::Tensor({"0", "IntStorage", 2, 0, {2}, {1}})}}),
      {{"ckpt/byteorder", "big"}, {"ckpt/data/0", std::string("\0\0\1\2\xff\xff\xff\xfe", 8)}}));
  EXPECT_TRUE(tensors.at("w").equal(torch::tensor({258, -2}, torch::kInt)));
}

TEST(TorchCheckpointTest, RejectsMalformedArchives) {
  const std::string weight = pickle::Dict({{"w", pickle::Tensor({})}});
  ExpectRejected(WriteZip({{"ckpt/version", "3\n"}}), "without <folder>/data.pkl");
  ExpectRejected(WriteZip({{"a/data.pkl", "."}, {"b/data.pkl", "."}}), "more than one data.pkl");
  ExpectRejected(Archive(weight, {}), "storage record ckpt/data/0 is missing");
  ExpectRejected(Archive(weight, {{"ckpt/data/0", FloatRecord(3)}}),
                 "has 12 bytes, not 4 Float elements");
  ExpectRejected(Archive(weight, {{"ckpt/byteorder", "middle"}, {"ckpt/data/0", FloatRecord(4)}}),
                 "unknown byteorder");
  ExpectRejected(
      Archive(pickle::Dict({{"w", pickle::Tensor({"0", "FloatStorage", 4, 2, {3}, {1}})}})),
      "reaches past its storage of 4 elements");
  ExpectRejected(
      Archive(pickle::Dict(
          {{"w", pickle::Tensor({})}, {"v", pickle::Tensor({"0", "IntStorage", 4, 0, {4}, {1}})}})),
      "storage 0 is referenced with different types or sizes");
  ExpectRejected(Archive(pickle::Dict({{"w", pickle::Tensor({})}, {"w", pickle::Tensor({})}})),
                 "tensor \"w\" appears twice");
  ExpectRejected(Archive("]"), "not a dict of tensors");
  ExpectRejected(Archive(pickle::Global("os", "system") + "(" + pickle::Str("true") + "tR"),
                 "global 'os.system'");
  // d = {}; d['self'] = d
  ExpectRejected(Archive("}q\x00"s + pickle::Str("self") + "h\x00s"s),
                 "dict under \"self.\" is referenced twice");
  // d0 = {}; dK = {'a': dK-1, 'b': dK-1}: 2**30 paths to d0 if followed.
  std::string shared = "}r" + LittleEndianBytes(0, 4);
  for (int level = 1; level <= 30; ++level) {
    shared = "}r" + LittleEndianBytes(level, 4) + "(" + pickle::Str("a") + shared +
             pickle::Str("b") + "j" + LittleEndianBytes(level - 1, 4) + "u";
  }
  ExpectRejected(Archive("}" + pickle::Str("top") + shared + "s"), "referenced twice");
  // {'k': {'k': ... {} ...}}, 40 deep.
  std::string deep;
  for (int level = 0; level < 40; ++level) deep += "}" + pickle::Str("k");
  ExpectRejected(Archive(deep + "}" + std::string(40, 's')), "nested deeper than 32");
}

TEST(TorchCheckpointTest, RejectsTruncatedAndCorruptedFixtures) {
  DEPTH_REQUIRE_FIXTURE(path, "stereoanywhere_seeded.pth");
  const std::string bytes = ReadFileBytes(path);
  for (const std::size_t size :
       {std::size_t{0}, std::size_t{100}, bytes.size() / 2, bytes.size() - 1}) {
    EXPECT_THROW(ReadTorchCheckpointFromBuffer(bytes.substr(0, size)), CheckpointError) << size;
  }
  // The first tensor's storage is 64 floats; claim 65 in its persistent id
  // (and record the edited pickle's CRC, so that the storage check is reached).
  std::string corrupted = bytes;
  const std::size_t numel = corrupted.find("cpuq\tK@");
  ASSERT_NE(numel, std::string::npos);
  corrupted[numel + 6] = 'A';
  RecordCrc(corrupted, "stereoanywhere_seeded/data.pkl");
  ExpectRejected(corrupted, "has 256 bytes, not 65 Float elements");
}

// A flipped bit in a stored tensor is refused, naming the file and the entry.
TEST(TorchCheckpointTest, RefusesAFlippedBitInAStoredTensor) {
  DEPTH_REQUIRE_FIXTURE(path, "stereoanywhere_seeded.pth");
  std::string bytes = ReadFileBytes(path);
  const std::string entry = "stereoanywhere_seeded/data/17";
  const std::size_t at = EntryOffset(bytes, entry);
  bytes[at + 5] = static_cast<char>(bytes[at + 5] ^ 0x10);
  const std::string corrupt_path =
      (std::filesystem::temp_directory_path() / "depth_flipped_bit_test.pth").string();
  std::ofstream(corrupt_path, std::ios::binary) << bytes;
  try {
    ReadCheckpoint(corrupt_path);
    ADD_FAILURE() << "a flipped bit was accepted";
  } catch (const CheckpointError& error) {
    EXPECT_THAT(error.what(), StartsWith(corrupt_path + ": "));
    EXPECT_THAT(error.what(), HasSubstr("zip entry \"" + entry + "\" fails its CRC-32 check"));
  }
  std::filesystem::remove(corrupt_path);
}

}  // namespace
}  // namespace depth::model
