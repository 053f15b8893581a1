// The entries of a zip archive as torch.save writes it: listed by the central
// directory, zip64 records honoured, contents stored uncompressed, each stored
// entry checked against its CRC-32. Contents are views into the caller's
// buffer; nothing is copied.
#ifndef DEPTH_MODEL_CHECKPOINT_ZIP_ARCHIVE_H_
#define DEPTH_MODEL_CHECKPOINT_ZIP_ARCHIVE_H_

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace depth::model {

class ZipArchive {
 public:
  // Indexes `bytes`, which must outlive the archive. Throws CheckpointError
  // unless the archive's structure is sound, every entry lies inside it and
  // every stored entry matches the CRC-32 of the central directory (a flipped
  // bit in a tensor is refused, naming the entry; ~0.6 ms per MB).
  explicit ZipArchive(std::string_view bytes);

  // Entry names, sorted.
  std::vector<std::string> Names() const;
  bool Contains(const std::string& name) const { return entries_.count(name) != 0; }
  // Contents of an entry, nullopt when absent. Throws CheckpointError for a
  // compressed entry: torch.save stores its records, and only other writers
  // (TorchScript's code files, re-zipped archives) compress.
  std::optional<std::string_view> Find(const std::string& name) const;

 private:
  struct Entry {
    std::string_view data;  // as stored, possibly compressed
    std::uint16_t method;   // 0: stored
  };
  std::map<std::string, Entry> entries_;
};

}  // namespace depth::model

#endif  // DEPTH_MODEL_CHECKPOINT_ZIP_ARCHIVE_H_
