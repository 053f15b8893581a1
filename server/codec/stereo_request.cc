#include "server/codec/stereo_request.h"

#include <cmath>

#include "absl/strings/str_cat.h"
#include "proto/wire/depth_from_disparity.h"
#include "proto/wire/image_codec.h"
#include "proto/wire/map_codec.h"

namespace depth::server {

absl::StatusOr<ResponsePlan> PlanResponse(const depth::v1::StereoOptions& options) {
  ResponsePlan plan;
  if (!depth::v1::MapEncoding_IsValid(options.encoding())) {
    return absl::InvalidArgumentError(
        absl::StrCat("options.encoding: unknown value ", options.encoding()));
  }
  plan.encoding = options.encoding() == depth::v1::MAP_ENCODING_UNSPECIFIED
                      ? depth::v1::MAP_ENCODING_FLOAT32
                      : options.encoding();
  if (!(options.png16_scale() >= 0) || !std::isfinite(options.png16_scale())) {
    return absl::InvalidArgumentError("options.png16_scale: must be finite and >= 0");
  }
  plan.png16_scale = options.png16_scale();
  if (!(options.focal_baseline() >= 0) || !std::isfinite(options.focal_baseline())) {
    return absl::InvalidArgumentError("options.focal_baseline: must be finite and >= 0");
  }
  plan.focal_baseline = options.focal_baseline();

  if (options.outputs().empty()) {
    plan.disparity = plan.confidence = true;
    plan.depth = plan.focal_baseline > 0;
    return plan;
  }
  for (int i = 0; i < options.outputs_size(); ++i) {
    switch (options.outputs(i)) {
      case depth::v1::OUTPUT_DISPARITY: plan.disparity = true; break;
      case depth::v1::OUTPUT_CONFIDENCE: plan.confidence = true; break;
      case depth::v1::OUTPUT_SCALED_MONO_LEFT: plan.scaled_mono_left = true; break;
      case depth::v1::OUTPUT_SCALED_MONO_RIGHT: plan.scaled_mono_right = true; break;
      case depth::v1::OUTPUT_MONO_LEFT: plan.mono_left = true; break;
      case depth::v1::OUTPUT_MONO_RIGHT: plan.mono_right = true; break;
      case depth::v1::OUTPUT_DEPTH:
        if (plan.focal_baseline <= 0) {
          return absl::InvalidArgumentError(
              "options.outputs: OUTPUT_DEPTH needs options.focal_baseline > 0");
        }
        plan.depth = true;
        break;
      default:
        return absl::InvalidArgumentError(
            absl::StrCat("options.outputs[", i, "]: unknown value ", options.outputs(i)));
    }
  }
  return plan;
}

absl::StatusOr<PreparedStereo> PrepareStereo(const depth::v1::StereoRequest& request,
                                             const depth::v1::StereoOptions& options,
                                             const RequestLimits& limits) {
  absl::StatusOr<ResponsePlan> plan = PlanResponse(options);
  if (!plan.ok()) return plan.status();
  if (options.iterations() > limits.max_iterations) {
    return absl::InvalidArgumentError(absl::StrCat(
        "options.iterations: ", options.iterations(), " exceeds the maximum ", limits.max_iterations));
  }
  if (!request.has_left()) return absl::InvalidArgumentError("left: missing");
  if (!request.has_right()) return absl::InvalidArgumentError("right: missing");

  PreparedStereo prepared;
  prepared.plan = *plan;
  StereoInput& input = prepared.job.input;
  absl::StatusOr<cv::Mat> left = DecodeImage(request.left(), "left", limits.image);
  if (!left.ok()) return left.status();
  absl::StatusOr<cv::Mat> right = DecodeImage(request.right(), "right", limits.image);
  if (!right.ok()) return right.status();
  if (left->size() != right->size()) {
    return absl::InvalidArgumentError(absl::StrCat("right: size ", right->cols, "x", right->rows,
                                                   " differs from left ", left->cols, "x",
                                                   left->rows));
  }
  input.left_rgb = std::move(*left);
  input.right_rgb = std::move(*right);
  const ResponsePlan& p = *plan;
  const int maps = p.disparity + p.confidence + p.scaled_mono_left + p.scaled_mono_right +
                   p.mono_left + p.mono_right + p.depth;
  if (absl::Status fits = CheckResponseFits(maps, p.encoding, input.left_rgb.cols,
                                            input.left_rgb.rows, int64_t(request.tag().size()),
                                            limits);
      !fits.ok()) {
    return fits;
  }

  if (request.has_mono_left() != request.has_mono_right()) {
    return absl::InvalidArgumentError(request.has_mono_left() ? "mono_right: missing (send both)"
                                                              : "mono_left: missing (send both)");
  }
  if (request.has_mono_left()) {
    absl::StatusOr<cv::Mat> ml =
        wire::DecodeMonoMap(request.mono_left(), "mono_left", input.left_rgb.cols, input.left_rgb.rows);
    if (!ml.ok()) return ml.status();
    absl::StatusOr<cv::Mat> mr = wire::DecodeMonoMap(request.mono_right(), "mono_right",
                                               input.left_rgb.cols, input.left_rgb.rows);
    if (!mr.ok()) return mr.status();
    input.mono_left = std::move(*ml);
    input.mono_right = std::move(*mr);
  }
  input.iterations =
      int(options.iterations() == 0 ? limits.default_iterations : options.iterations());
  input.min_iterations = int(limits.min_iterations);
  prepared.job.want_mono = plan->mono_left || plan->mono_right;
  if (absl::Status s = ApplyMemoryOptions(options, limits, &prepared.job); !s.ok()) return s;
  return prepared;
}

absl::Status ApplyMemoryOptions(const depth::v1::StereoOptions& options,
                                const RequestLimits& limits, StereoJob* job) {
  const uint32_t vol_downsample =
      options.has_vol_downsample() ? options.vol_downsample() : limits.default_vol_downsample;
  if (vol_downsample > limits.max_vol_downsample) {
    return absl::InvalidArgumentError(absl::StrCat("options.vol_downsample: ", vol_downsample,
                                                   " exceeds the maximum ",
                                                   limits.max_vol_downsample));
  }
  job->input.vol_downsample = int(vol_downsample);
  const float scale = options.inference_scale();
  if (!std::isfinite(scale) || (scale != 0 && scale < 1)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "options.inference_scale: must be finite and >= 1 (0 = full size), got ", scale));
  }
  job->inference_scale = scale;
  job->allow_downscale = options.allow_downscale();
  return absl::OkStatus();
}

absl::Status CheckResponseFits(int maps, depth::v1::MapEncoding encoding, int width, int height,
                               int64_t other_bytes, const RequestLimits& limits) {
  // Room for the fields other than map payloads (sizes, timings, identities).
  constexpr int64_t kFixedFieldsBytes = 4096;
  if (encoding == depth::v1::MAP_ENCODING_UNSPECIFIED) encoding = depth::v1::MAP_ENCODING_FLOAT32;
  const std::optional<int64_t> per_map = wire::RawMapBytes(encoding, width, height);
  if (limits.max_response_bytes <= 0 || !per_map) return absl::OkStatus();
  const int64_t total = maps * *per_map + other_bytes + kFixedFieldsBytes;
  if (total <= limits.max_response_bytes) return absl::OkStatus();
  return absl::ResourceExhaustedError(absl::StrCat(
      "response: ", maps, " map(s) of ", width, "x", height, " as ",
      depth::v1::MapEncoding_Name(encoding), " make a response of ", total,
      " bytes, larger than the server's max message size of ", limits.max_response_bytes,
      " bytes; ask for fewer outputs, FLOAT16 or PNG16"));
}

absl::Status FillStereoResponse(const StereoJobResult& result, const ResponsePlan& plan,
                                depth::v1::StereoResponse* response) {
  const StereoOutput& out = result.output;
  auto put = [&](bool wanted, const cv::Mat& map, depth::v1::Map* (depth::v1::StereoResponse::*field)())
      -> absl::Status {
    if (!wanted || map.empty()) return absl::OkStatus();
    absl::StatusOr<depth::v1::Map> encoded = wire::EncodeMap(map, plan.encoding, plan.png16_scale);
    if (!encoded.ok()) return absl::InternalError(encoded.status().message());
    *(response->*field)() = *std::move(encoded);
    return absl::OkStatus();
  };
  using R = depth::v1::StereoResponse;
  for (absl::Status s : {
           put(plan.disparity, out.disparity, &R::mutable_disparity),
           put(plan.confidence, out.confidence, &R::mutable_confidence),
           put(plan.scaled_mono_left, out.scaled_mono_left, &R::mutable_scaled_mono_left),
           put(plan.scaled_mono_right, out.scaled_mono_right, &R::mutable_scaled_mono_right),
           put(plan.mono_left, result.mono_left, &R::mutable_mono_left),
           put(plan.mono_right, result.mono_right, &R::mutable_mono_right),
           put(plan.depth, plan.depth ? wire::DepthFromDisparity(out.disparity, plan.focal_baseline)
                                      : cv::Mat(),
               &R::mutable_depth),
       }) {
    if (!s.ok()) return s;
  }
  response->set_iterations_run(uint32_t(out.iterations_run));
  response->set_budget_cut(out.budget_cut);
  response->set_inference_scale(result.inference_scale);
  return absl::OkStatus();
}

}  // namespace depth::server
