// Writing zip archives the way torch.save does, the counterpart of
// ZipArchive: every entry stored uncompressed, its CRC-32 (crc32.h) in the
// local header and in the central directory, zip64 records on request. For
// benchmarks and tests that need checkpoints without Python; the service
// never writes one. Pure function: the whole archive is built in memory; no
// I/O, no errors.
#ifndef DEPTH_MODEL_CHECKPOINT_ZIP_WRITER_H_
#define DEPTH_MODEL_CHECKPOINT_ZIP_WRITER_H_

#include <cstdint>
#include <string>
#include <vector>

namespace depth::model {

struct ZipWriterEntry {
  std::string name;
  std::string data;  // written as given, whatever `method` says
  // The compression method recorded in the headers: 0 (stored) for a real
  // archive; another value makes the reader's refusal testable.
  std::uint16_t method = 0;
};

struct ZipWriterOptions {
  // Saturate the 32-bit size and offset fields and write zip64 records (as
  // torch.save does past 4 GiB).
  bool zip64 = false;
  std::string comment;  // the end record's archive comment
};

// The archive of `entries`, in order.
std::string WriteZip(const std::vector<ZipWriterEntry>& entries,
                     const ZipWriterOptions& options = {});

}  // namespace depth::model

#endif  // DEPTH_MODEL_CHECKPOINT_ZIP_WRITER_H_
