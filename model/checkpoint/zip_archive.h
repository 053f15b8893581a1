// The members of a zip archive as torch.save writes it: stored (uncompressed)
// entries listed by the central directory, zip64 records honoured. Members are
// views into the caller's buffer; nothing is copied.
#ifndef DEPTH_MODEL_CHECKPOINT_ZIP_ARCHIVE_H_
#define DEPTH_MODEL_CHECKPOINT_ZIP_ARCHIVE_H_

#include <map>
#include <optional>
#include <string>
#include <string_view>

namespace depth::model {

class ZipArchive {
 public:
  // Indexes `bytes`, which must outlive the archive. Throws CheckpointError
  // on anything but a well-formed archive of stored entries.
  explicit ZipArchive(std::string_view bytes);

  // Member contents by name.
  const std::map<std::string, std::string_view>& entries() const { return entries_; }
  std::optional<std::string_view> Find(const std::string& name) const;

 private:
  std::map<std::string, std::string_view> entries_;
};

}  // namespace depth::model

#endif  // DEPTH_MODEL_CHECKPOINT_ZIP_ARCHIVE_H_
