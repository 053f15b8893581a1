#include "server/models/fingerprint.h"

#include <gtest/gtest.h>
#include <fcntl.h>
#include <sys/stat.h>

#include <filesystem>
#include <fstream>

#include "server/models/model_repository.h"
#include "tests/support/test_directory.h"

namespace depth::server {
namespace {

namespace fs = std::filesystem;

void Write(const fs::path& path, const std::string& bytes) {
  fs::create_directories(path.parent_path());
  std::ofstream(path, std::ios::binary) << bytes;
}

TEST(FingerprintTest, Sha256OfKnownText) {
  EXPECT_EQ(Sha256Hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
}

TEST(FingerprintTest, AVersionChangesWithTheConfigOrAnyFileAndOnlyThen) {
  const fs::path dir = testing::FreshTestDirectory();
  Write(dir / "a.pth", "weights a");
  Write(dir / "b.pth", "weights b");
  const std::vector<std::string> files = {(dir / "a.pth").string(), (dir / "b.pth").string()};
  Fingerprinter fingerprints;
  int64_t bytes = 0;
  absl::StatusOr<std::string> v1 = fingerprints.Version("engine: x", files, &bytes);
  ASSERT_TRUE(v1.ok()) << v1.status();
  EXPECT_EQ(v1->size(), 16u);
  EXPECT_EQ(bytes, 18);
  EXPECT_EQ(*fingerprints.Version("engine: x", files), *v1);
  EXPECT_EQ(*Fingerprinter().Version("engine: x", files), *v1);  // not the cache's doing
  EXPECT_NE(*fingerprints.Version("engine: y", files), *v1);

  // An atomic rename of other weights onto b.pth.
  Write(dir / "b.tmp", "weights B");
  fs::rename(dir / "b.tmp", dir / "b.pth");
  absl::StatusOr<std::string> v2 = fingerprints.Version("engine: x", files);
  ASSERT_TRUE(v2.ok());
  EXPECT_NE(*v2, *v1);
  // The same two files in other roles are another version.
  EXPECT_NE(*fingerprints.Version("engine: x", {files[1], files[0]}), *v2);
}

TEST(FingerprintTest, AMissingFileIsNotFoundNamingIt) {
  const fs::path dir = testing::FreshTestDirectory();
  Fingerprinter fingerprints;
  absl::StatusOr<std::string> version =
      fingerprints.Version("", {(dir / "gone.pth").string()});
  ASSERT_EQ(version.status().code(), absl::StatusCode::kNotFound);
  EXPECT_NE(version.status().message().find("gone.pth"), std::string::npos);
}

TEST(FingerprintTest, AnUnchangedStatIsNotHashedAgain) {
  const fs::path dir = testing::FreshTestDirectory();
  const fs::path file = dir / "w.pth";
  Write(file, "aaaa");
  struct stat before;
  ASSERT_EQ(::stat(file.c_str(), &before), 0);
  Fingerprinter fingerprints;
  const std::string first = fingerprints.Digest(file.string())->sha256_hex;
  // Same size, same inode, the old time put back: the cache answers.
  { std::fstream(file, std::ios::binary | std::ios::in | std::ios::out) << "bbbb"; }
  const struct timespec times[2] = {before.st_atim, before.st_mtim};
  ASSERT_EQ(::utimensat(AT_FDCWD, file.c_str(), times, 0), 0);
  EXPECT_EQ(fingerprints.Digest(file.string())->sha256_hex, first);
  EXPECT_NE(Fingerprinter().Digest(file.string())->sha256_hex, first);
}

TEST(ScanModelDirectoryTest, FindsModelFoldersAndReportsTheirErrors) {
  const fs::path root = testing::FreshTestDirectory();
  Write(root / "fast" / "model.pbtxt", "engine: \"sgbm\"\n");
  Write(root / "sa" / "model.pbtxt", "engine: \"stereoanywhere\" stereo_weights: \"sa.pth\"\n");
  Write(root / "sa" / "sa.pth", "weights");
  Write(root / "broken" / "model.pbtxt", "engine: \"sgbm\"\nbogus: 1\n");
  Write(root / "missing" / "model.pbtxt",
        "engine: \"stereoanywhere\" stereo_weights: \"none.pth\"\n");
  Write(root / "notes" / "README", "not a model");
  Write(root / "..data" / "model.pbtxt", "engine: \"sgbm\"\n");  // a volume's own folder
  Fingerprinter fingerprints;
  absl::StatusOr<std::map<std::string, ModelSource>> models =
      ScanModelDirectory(root.string(), fingerprints);
  ASSERT_TRUE(models.ok()) << models.status();
  ASSERT_EQ(models->size(), 4u);
  EXPECT_TRUE(models->at("fast").error.ok());
  EXPECT_FALSE(models->at("fast").version.empty());
  const ModelSource& sa = models->at("sa");
  ASSERT_TRUE(sa.error.ok()) << sa.error;
  EXPECT_EQ(sa.config.stereo_weights(), (root / "sa" / "sa.pth").string());
  EXPECT_EQ(sa.files_bytes, 7);
  EXPECT_NE(models->at("broken").error.message().find("model.pbtxt:2:6:"), std::string::npos)
      << models->at("broken").error;
  EXPECT_EQ(models->at("missing").error.code(), absl::StatusCode::kNotFound);
  EXPECT_FALSE(ScanModelDirectory((root / "absent").string(), fingerprints).ok());
}

}  // namespace
}  // namespace depth::server
