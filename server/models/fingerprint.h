// Model versions: a version is a fingerprint (SHA-256, 16 hex digits shown)
// of a model's configuration text and of every file it names, so it changes
// when any of them changes and never otherwise.
//
// Files are hashed by content; a file whose size, modification time, inode
// and device are unchanged since its last hash is not read again, so that
// polling a repository of large checkpoints costs a stat per file. An atomic
// rename onto a file changes its inode, an edit its time.
//
// Thread-safe. NOT_FOUND naming the file when it is missing, INTERNAL when it
// cannot be read.
#ifndef DEPTH_SERVER_MODELS_FINGERPRINT_H_
#define DEPTH_SERVER_MODELS_FINGERPRINT_H_

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "absl/synchronization/mutex.h"

namespace depth::server {

// One file's digest and size.
struct FileDigest {
  std::string sha256_hex;
  int64_t bytes = 0;
};

class Fingerprinter {
 public:
  absl::StatusOr<FileDigest> Digest(const std::string& path);

  // The version of a configuration text and the files it names (in order).
  // Also returns the files' total size in `files_bytes` when not null.
  absl::StatusOr<std::string> Version(absl::string_view config_text,
                                      const std::vector<std::string>& files,
                                      int64_t* files_bytes = nullptr);

 private:
  struct Stamp {
    int64_t bytes = 0;
    int64_t mtime_ns = 0;
    uint64_t inode = 0;
    uint64_t device = 0;
    bool operator==(const Stamp& o) const {
      return bytes == o.bytes && mtime_ns == o.mtime_ns && inode == o.inode && device == o.device;
    }
  };
  struct Cached {
    Stamp stamp;
    std::string sha256_hex;
  };

  absl::Mutex mu_;
  std::map<std::string, Cached> cache_ ABSL_GUARDED_BY(mu_);
};

// SHA-256 of `bytes` in lower-case hex.
std::string Sha256Hex(absl::string_view bytes);

}  // namespace depth::server

#endif  // DEPTH_SERVER_MODELS_FINGERPRINT_H_
