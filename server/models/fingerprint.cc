#include "server/models/fingerprint.h"

#include <sys/stat.h>

#include <fstream>
#include <memory>

#include <openssl/evp.h>

#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"

namespace depth::server {
namespace {

// Shown digits of a version: 64 bits, plenty to tell versions apart.
constexpr size_t kVersionHexDigits = 16;

struct DigestContext {
  DigestContext() : ctx(EVP_MD_CTX_new()) { EVP_DigestInit_ex(ctx, EVP_sha256(), nullptr); }
  ~DigestContext() { EVP_MD_CTX_free(ctx); }
  void Update(absl::string_view bytes) { EVP_DigestUpdate(ctx, bytes.data(), bytes.size()); }
  std::string FinalHex() {
    unsigned char digest[EVP_MAX_MD_SIZE];
    unsigned int length = 0;
    EVP_DigestFinal_ex(ctx, digest, &length);
    return absl::BytesToHexString(
        absl::string_view(reinterpret_cast<const char*>(digest), length));
  }
  EVP_MD_CTX* ctx;
};

}  // namespace

std::string Sha256Hex(absl::string_view bytes) {
  DigestContext digest;
  digest.Update(bytes);
  return digest.FinalHex();
}

absl::StatusOr<FileDigest> Fingerprinter::Digest(const std::string& path) {
  struct stat st;
  if (::stat(path.c_str(), &st) != 0) return absl::NotFoundError(absl::StrCat(path, ": missing"));
  if (!S_ISREG(st.st_mode)) return absl::NotFoundError(absl::StrCat(path, ": not a file"));
  const Stamp stamp{int64_t(st.st_size), int64_t(st.st_mtim.tv_sec) * 1000000000 + st.st_mtim.tv_nsec,
                    uint64_t(st.st_ino), uint64_t(st.st_dev)};
  {
    absl::MutexLock lock(&mu_);
    auto it = cache_.find(path);
    if (it != cache_.end() && it->second.stamp == stamp) {
      return FileDigest{it->second.sha256_hex, stamp.bytes};
    }
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::InternalError(absl::StrCat(path, ": cannot be read"));
  DigestContext digest;
  auto buffer = std::make_unique<char[]>(1 << 20);
  while (in) {
    in.read(buffer.get(), 1 << 20);
    digest.Update(absl::string_view(buffer.get(), size_t(in.gcount())));
  }
  if (in.bad()) return absl::InternalError(absl::StrCat(path, ": read error"));
  std::string hex = digest.FinalHex();
  absl::MutexLock lock(&mu_);
  cache_[path] = Cached{stamp, hex};
  return FileDigest{std::move(hex), stamp.bytes};
}

absl::StatusOr<std::string> Fingerprinter::Version(absl::string_view config_text,
                                                   const std::vector<std::string>& files,
                                                   int64_t* files_bytes) {
  DigestContext version;
  version.Update(Sha256Hex(config_text));
  int64_t total = 0;
  for (const std::string& path : files) {
    absl::StatusOr<FileDigest> file = Digest(path);
    if (!file.ok()) return file.status();
    // The name too: swapping two files' roles is another version.
    version.Update(absl::StrCat("\n", path, "\n", file->sha256_hex));
    total += file->bytes;
  }
  if (files_bytes != nullptr) *files_bytes = total;
  return version.FinalHex().substr(0, kVersionHexDigits);
}

}  // namespace depth::server
