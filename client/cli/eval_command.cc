#include "client/cli/eval_command.h"

#include <cstdio>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client/cli/gt_metrics.h"
#include "client/cli/progress.h"
#include "client/depth_client.h"

namespace depth::client::cli {
namespace {

std::string Figures(const DisparityErrors& e, const char* prefix = "") {
  return absl::StrFormat("%sgt_pixels=%lld %sdensity=%.2f%% %sbad1=%.2f%% %sbad2=%.2f%% "
                         "%sbad3=%.2f%% %sepe=%.3f %sd1=%.2f%%",
                         prefix, static_cast<long long>(e.gt_pixels), prefix, e.Density(), prefix,
                         e.Bad1(), prefix, e.Bad2(), prefix, e.Bad3(), prefix, e.Epe(), prefix,
                         e.D1());
}

std::string MeanFigures(const MeanDisparityErrors& sums, const char* prefix) {
  const MeanDisparityErrors m = sums.Mean();
  return absl::StrFormat("%spairs=%d %sdensity=%.2f%% %sbad1=%.2f%% %sbad2=%.2f%% %sbad3=%.2f%% "
                         "%sepe=%.3f %sd1=%.2f%%",
                         prefix, m.pairs, prefix, m.density, prefix, m.bad1, prefix, m.bad2,
                         prefix, m.bad3, prefix, m.epe, prefix, m.d1);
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
  std::printf("eval format=%s pairs=%zu: figures over the pixels with ground truth; a pixel "
              "without an estimate counts as disparity 0 (its error is the whole true "
              "disparity); nocc_ = non-occluded pixels (%s), where the dataset has them; "
              "pairs= pools every pair's pixels, mean_ averages the per-pair figures\n",
              DatasetFormatName(options.format).c_str(), pairs->size(),
              options.format == DatasetFormat::kMiddlebury ? "mask0nocc.png" : "disp_noc_0");
  DisparityErrors overall, overall_nocc;
  MeanDisparityErrors mean, mean_nocc;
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
      mean.Add(*errors);
      std::string nocc_figures;
      if (!pair.nocc_path.empty()) {
        absl::StatusOr<cv::Mat> nocc_gt = NonOccludedGroundTruth(pair, options.format, *gt);
        if (!nocc_gt.ok()) return Named(nocc_gt.status(), pair.name);
        absl::StatusOr<DisparityErrors> nocc = MeasureDisparityErrors(result->disparity, *nocc_gt);
        if (!nocc.ok()) return Named(nocc.status(), pair.name);
        overall_nocc.Add(*nocc);
        mean_nocc.Add(*nocc);
        nocc_figures = " " + Figures(*nocc, "nocc_");
      }
      progress.PrintLine(absl::StrFormat("pair=%s size=%dx%d %s%s total_ms=%.1f", pair.name,
                                         gt->cols, gt->rows, Figures(*errors), nocc_figures,
                                         result->response.timings().total_ms()));
      progress.Update(static_cast<int64_t>(i + 1));
    }
  }
  std::printf("pairs=%zu %s\n", pairs->size(), Figures(overall).c_str());
  std::printf("%s\n", MeanFigures(mean, "mean_").c_str());
  if (mean_nocc.pairs > 0) {
    std::printf("nocc_pairs=%d %s\n", mean_nocc.pairs, Figures(overall_nocc, "nocc_").c_str());
    std::printf("%s\n", MeanFigures(mean_nocc, "mean_nocc_").c_str());
  }
  return absl::OkStatus();
}

}  // namespace depth::client::cli
