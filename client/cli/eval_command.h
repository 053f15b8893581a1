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
// Prints per pair `pair=NAME size=WxH gt_pixels=N density=% bad1=% bad2=%
// bad3=% epe=PX d1=% total_ms=MS`, then `pairs=N` and the same figures pooled
// over every pair's pixels (see DisparityErrors). Stops at the first failed
// call or file, naming it.
absl::Status RunEval(const EvalCommandOptions& options);

}  // namespace depth::client::cli

#endif  // DEPTH_CLIENT_CLI_EVAL_COMMAND_H_
