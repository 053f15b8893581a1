#include "client/cli/eval_command.h"

#include <cstdio>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client/cli/gt_metrics.h"
#include "client/cli/progress.h"
#include "client/depth_client.h"

namespace depth::client::cli {
namespace {

std::string Figures(const DisparityErrors& e) {
  return absl::StrFormat("gt_pixels=%lld density=%.2f%% bad1=%.2f%% bad2=%.2f%% bad3=%.2f%% "
                         "epe=%.3f d1=%.2f%%",
                         static_cast<long long>(e.gt_pixels), e.Density(), e.Bad1(), e.Bad2(),
                         e.Bad3(), e.Epe(), e.D1());
}

absl::Status Named(const absl::Status& status, const std::string& pair) {
  return absl::Status(status.code(), absl::StrCat("pair ", pair, ": ", status.message()));
}

}  // namespace

absl::Status RunEval(const EvalCommandOptions& options) {
  absl::StatusOr<std::vector<EvalPair>> pairs = ListDataset(options.dataset_dir, options.format);
  if (!pairs.ok()) return pairs.status();
  absl::StatusOr<std::unique_ptr<DepthClient>> client = DepthClient::Create(options.client);
  if (!client.ok()) return client.status();
  DisparityErrors overall;
  {
    ProgressBar progress("eval", static_cast<int64_t>(pairs->size()));
    for (size_t i = 0; i < pairs->size(); ++i) {
      const EvalPair& pair = (*pairs)[i];
      absl::StatusOr<cv::Mat> gt = ReadDatasetGroundTruth(pair, options.format);
      if (!gt.ok()) return Named(gt.status(), pair.name);
      absl::StatusOr<StereoFrame> frame = StereoFrameFromFiles(pair.left_path, pair.right_path);
      if (!frame.ok()) return Named(frame.status(), pair.name);
      frame->tag = pair.name;
      StereoCallOptions call = options.call;
      SetOutputs({v1::OUTPUT_DISPARITY}, &call.stereo);
      if (call.stereo.max_disparity() == 0) call.stereo.set_max_disparity(pair.disparity_levels);
      absl::StatusOr<StereoResult> result = (*client)->EstimateStereo(*frame, call);
      if (!result.ok()) return Named(result.status(), pair.name);
      absl::StatusOr<DisparityErrors> errors = MeasureDisparityErrors(result->disparity, *gt);
      if (!errors.ok()) return Named(errors.status(), pair.name);
      overall.Add(*errors);
      progress.PrintLine(absl::StrFormat("pair=%s size=%dx%d %s total_ms=%.1f", pair.name,
                                         gt->cols, gt->rows, Figures(*errors),
                                         result->response.timings().total_ms()));
      progress.Update(static_cast<int64_t>(i + 1));
    }
  }
  std::printf("pairs=%zu %s\n", pairs->size(), Figures(overall).c_str());
  return absl::OkStatus();
}

}  // namespace depth::client::cli
