// The stereo frames of a sequence for `depthctl stream`.
#ifndef DEPTH_CLIENT_CLI_FRAME_SOURCE_H_
#define DEPTH_CLIENT_CLI_FRAME_SOURCE_H_

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "client/messages.h"

namespace depth::client::cli {

// The paths matching a glob(7) pattern, sorted; empty when none match.
std::vector<std::string> SortedMatches(const std::string& pattern);

// Frames in order; not thread-safe.
class FrameSource {
 public:
  virtual ~FrameSource() = default;
  // The next frame (images only), nullopt after the last one. Errors name
  // the file that could not be read.
  virtual absl::StatusOr<std::optional<StereoFrame>> Next() = 0;
  // Number of frames, 0 when unknown.
  virtual int64_t size() const = 0;
};

// Image files matched by glob(7) patterns, paired in sorted order and sent as
// their encoded bytes. INVALID_ARGUMENT when nothing matches or the counts differ.
absl::StatusOr<std::unique_ptr<FrameSource>> OpenImageGlobs(const std::string& left_glob,
                                                            const std::string& right_glob);

// A video whose frames hold the left view in their left half and the right
// view in their right half. NOT_FOUND naming a file OpenCV cannot open.
absl::StatusOr<std::unique_ptr<FrameSource>> OpenSideBySideVideo(const std::string& path);

// Two synchronised videos, one per view; ends with the shorter one.
absl::StatusOr<std::unique_ptr<FrameSource>> OpenVideoPair(const std::string& left_path,
                                                           const std::string& right_path);

}  // namespace depth::client::cli

#endif  // DEPTH_CLIENT_CLI_FRAME_SOURCE_H_
