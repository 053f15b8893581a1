#include "model/checkpoint/zip_archive.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "model/checkpoint/byte_writer.h"
#include "model/checkpoint/checkpoint_error.h"
#include "model/checkpoint/read_file.h"
#include "model/checkpoint/zip_writer.h"
#include "tests/support/fixtures.h"

namespace depth::model {
namespace {

using ::testing::HasSubstr;

void ExpectRejected(const std::string& bytes, const std::string& message) {
  try {
    ZipArchive archive(bytes);
    ADD_FAILURE() << "accepted; expected an error containing: " << message;
  } catch (const CheckpointError& error) {
    EXPECT_THAT(error.what(), HasSubstr(message));
  }
}

const std::vector<ZipWriterEntry> kEntries = {
    {"archive/data.pkl", "pickle"},
    {"archive/data/0", std::string("\0\1\2", 3)},
    {"archive/version", "3\n"},
};

TEST(ZipArchiveTest, ReadsStoredEntries) {
  for (const bool zip64 : {false, true}) {
    const std::string bytes = WriteZip(kEntries, {zip64, "a comment"});
    const ZipArchive archive(bytes);
    EXPECT_EQ(archive.Names().size(), 3u);
    EXPECT_EQ(archive.Find("archive/data.pkl"), "pickle");
    EXPECT_EQ(archive.Find("archive/data/0"), std::string_view("\0\1\2", 3));
    EXPECT_EQ(archive.Find("archive/missing"), std::nullopt);
  }
}

TEST(ZipArchiveTest, IndexesTheTorchFixture) {
  DEPTH_REQUIRE_FIXTURE(path, "stereoanywhere_seeded.pth");
  const std::string bytes = ReadFileBytes(path);
  const ZipArchive archive(bytes);
  EXPECT_EQ(archive.Names().size(), 372u);
  EXPECT_EQ(archive.Find("stereoanywhere_seeded/version"), "3\n");
  EXPECT_EQ(archive.Find("stereoanywhere_seeded/data/0")->size(), 256u);
}

TEST(ZipArchiveTest, RejectsTruncatedOrForeignBytes) {
  const std::string bytes = WriteZip(kEntries);
  ExpectRejected("", "too short");
  ExpectRejected(std::string(100, 'x'), "not a zip archive");
  ExpectRejected(bytes.substr(0, bytes.size() - 5), "not a zip archive");
  // Without its head the directory points past the data it describes.
  ExpectRejected(bytes.substr(10), "");
  for (std::size_t cut = 1; cut < bytes.size(); ++cut) {
    EXPECT_THROW(ZipArchive(bytes.substr(0, cut)), CheckpointError) << cut;
  }
}

TEST(ZipArchiveTest, RefusesCompressedContentsAndDuplicateEntries) {
  const std::string compressed = WriteZip({{"a/code.py", "x", 8}});
  const ZipArchive archive(compressed);
  EXPECT_TRUE(archive.Contains("a/code.py"));
  EXPECT_THAT([&] { archive.Find("a/code.py"); },
              ::testing::ThrowsMessage<CheckpointError>(HasSubstr("is compressed (method 8)")));
  ExpectRejected(WriteZip({{"a/x", "1"}, {"a/x", "2"}}), "lists \"a/x\" twice");
}

TEST(ZipArchiveTest, RejectsDirectoriesThatPointOutside) {
  const std::string bytes = WriteZip({{"a/x", "12345"}});
  const std::size_t end = bytes.size() - 22;
  std::string bad_offset = bytes;
  bad_offset.replace(end + 16, 4, LittleEndianBytes(1u << 30, 4));
  ExpectRejected(bad_offset, "past the end");

  std::string bad_size = bytes;
  const std::size_t central = bytes.find("PK\x01\x02");
  bad_size.replace(central + 20, 8,
                   LittleEndianBytes(0x1000, 4) + LittleEndianBytes(0x1000, 4));
  ExpectRejected(bad_size, "truncated data");

  std::string bad_local = bytes;
  bad_local[0] = 'Q';
  ExpectRejected(bad_local, "no local header");

  std::string renamed = bytes;
  renamed[30] = 'b';
  ExpectRejected(renamed, "local header names a different file");
}

TEST(ZipArchiveTest, RefusesAnEntryThatFailsItsCrc) {
  for (const bool zip64 : {false, true}) {
    std::string bytes = WriteZip(kEntries, {zip64, ""});
    const std::size_t at = bytes.find(std::string("\0\1\2", 3));
    ASSERT_NE(at, std::string::npos);
    bytes[at + 1] = '\3';  // one bit of archive/data/0
    ExpectRejected(bytes, "zip entry \"archive/data/0\" fails its CRC-32 check");
  }
}

TEST(ZipArchiveTest, RejectsABrokenZip64Record) {
  std::string bytes = WriteZip(kEntries, {true, ""});
  bytes[bytes.find("PK\x06\x06")] = 'Q';
  ExpectRejected(bytes, "zip64 end-of-central-directory");
}

}  // namespace
}  // namespace depth::model
