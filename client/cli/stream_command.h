// `depthctl stream`: a sequence through one StreamStereo call.
#ifndef DEPTH_CLIENT_CLI_STREAM_COMMAND_H_
#define DEPTH_CLIENT_CLI_STREAM_COMMAND_H_

#include <cstdint>
#include <optional>
#include <string>

#include "absl/status/status.h"
#include "client/calibration_files.h"
#include "client/client_options.h"
#include "client/map_io.h"
#include "client/messages.h"
#include "client/stereo_stream.h"

namespace depth::client::cli {

struct StreamCommandOptions {
  ClientOptions client;
  // Exactly one source: both globs, `video` (side by side), or both videos.
  std::string left_glob;
  std::string right_glob;
  std::string video_path;
  std::string left_video_path;
  std::string right_video_path;
  // Frame i goes to <out_dir>/<i as 6 digits>/ (nothing for dropped frames).
  std::string out_dir;
  // Stop after this many frames; 0 = the whole source.
  int64_t max_frames = 0;
  StreamOptions stream;
  // Optional cameras (--calib), sent with the first frame; depth_mm.png when
  // its unit is metres.
  std::optional<CalibrationFile> calibration;
  // No `call.stereo` outputs = DefaultStereoOutputs(call).
  StereoCallOptions call;
  // Disparity preview range; unset bounds come from the first answered frame
  // and stay fixed so that the previews do not flicker.
  ColorizeOptions colors;
};

// Prints a progress bar on a terminal, then `frames=N fps=X dropped=D
// reconnects=R`; each resume of the stream is logged on stderr.
absl::Status RunStream(const StreamCommandOptions& options);

}  // namespace depth::client::cli

#endif  // DEPTH_CLIENT_CLI_STREAM_COMMAND_H_
