// `depthctl eval`: every pair of a benchmark folder against the server,
// scored against its ground truth.
#ifndef DEPTH_CLIENT_CLI_EVAL_COMMAND_H_
#define DEPTH_CLIENT_CLI_EVAL_COMMAND_H_

#include <string>

#include "absl/status/status.h"
#include "client/cli/eval_dataset.h"
#include "client/client_options.h"
#include "client/messages.h"

namespace depth::client::cli {

struct EvalCommandOptions {
  ClientOptions client;
  std::string dataset_dir;
  DatasetFormat format = DatasetFormat::kMiddlebury;
  // Its outputs are overridden (disparity only); max_disparity 0 = each
  // Middlebury scene's ndisp when its calib.txt gives one.
  StereoCallOptions call;
};

// One call per pair, in name order, with a progress bar on a terminal.
// Prints a header line (the format, the pairs, the hole policy of
// DisparityErrors), per pair `pair=NAME size=WxH gt_pixels=N density=%
// bad1=% bad2=% bad3=% epe=PX d1=%` (then the same with nocc_ over the
// non-occluded pixels, when the pair has a mask or disp_noc_0) and
// `total_ms=MS`, then `pairs=N` and the figures pooled over every pair's
// pixels, `mean_pairs=N mean_...` averaged pair by pair (Middlebury's
// per-image figures), and both again with nocc_ when any pair had them.
// Stops at the first failed call or file, naming it.
absl::Status RunEval(const EvalCommandOptions& options);

}  // namespace depth::client::cli

#endif  // DEPTH_CLIENT_CLI_EVAL_COMMAND_H_
