#include "server/codec/stereo_request.h"

#include <cmath>

#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "proto/wire/image_codec.h"
#include "server/codec/disparity_geometry.h"
#include "proto/wire/map_codec.h"

namespace depth::server {

int ResponsePlan::MapCount() const {
  return disparity + confidence + scaled_mono_left + scaled_mono_right + mono_left + mono_right +
         depth + 3 * point_cloud + disparity_right + stereo_confidence;
}

absl::StatusOr<ResponsePlan> PlanResponse(const depth::v1::StereoOptions& options) {
  ResponsePlan plan;
  if (!depth::v1::MapEncoding_IsValid(options.encoding())) {
    return absl::InvalidArgumentError(
        absl::StrCat("options.encoding: unknown value ", options.encoding()));
  }
  if (!depth::v1::FramePolicy_IsValid(options.frame_policy())) {
    return absl::InvalidArgumentError(
        absl::StrCat("options.frame_policy: unknown value ", options.frame_policy()));
  }
  plan.encoding = options.encoding() == depth::v1::MAP_ENCODING_UNSPECIFIED
                      ? depth::v1::MAP_ENCODING_FLOAT32
                      : options.encoding();
  if (!(options.png16_scale() >= 0) || !std::isfinite(options.png16_scale())) {
    return absl::InvalidArgumentError("options.png16_scale: must be finite and >= 0");
  }
  plan.png16_scale = options.png16_scale();
  if (!(options.focal_baseline() >= 0 && options.focal_baseline() <= kMaxFocalBaseline)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "options.focal_baseline: must be between 0 and ", kMaxFocalBaseline));
  }
  plan.focal_baseline = options.focal_baseline();
  if (!(options.min_confidence() >= 0 && options.min_confidence() <= 1)) {
    return absl::InvalidArgumentError("options.min_confidence: must be in [0, 1] (0 = off)");
  }
  plan.min_confidence = options.min_confidence();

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
      case depth::v1::OUTPUT_DEPTH: plan.depth = true; break;
      case depth::v1::OUTPUT_POINT_CLOUD: plan.point_cloud = true; break;
      case depth::v1::OUTPUT_DISPARITY_RIGHT: plan.disparity_right = true; break;
      case depth::v1::OUTPUT_STEREO_CONFIDENCE: plan.stereo_confidence = true; break;
      default:
        return absl::InvalidArgumentError(
            absl::StrCat("options.outputs[", i, "]: unknown value ", options.outputs(i)));
    }
  }
  if (plan.point_cloud && plan.encoding == depth::v1::MAP_ENCODING_PNG16) {
    return absl::InvalidArgumentError(
        "options.encoding: PNG16 cannot carry OUTPUT_POINT_CLOUD (signed 3-channel values); "
        "use FLOAT32 or FLOAT16");
  }
  return plan;
}

namespace {

absl::Status Invalid(absl::string_view message) { return absl::InvalidArgumentError(message); }

// Decodes both views, keeping a gray pair single-channel. A calibration
// refers to the sensor's pixels, so with one EXIF orientation is ignored (as
// the clients do when they colour point clouds).
absl::Status DecodePair(const depth::v1::StereoRequest& request, const RequestLimits& limits,
                        const std::function<absl::Status()>& still_open, StereoInput* input) {
  const ExifOrientation orientation =
      request.has_calibration() ? ExifOrientation::kIgnore : ExifOrientation::kApply;
  absl::StatusOr<cv::Mat> left =
      DecodeImage(request.left(), "left", limits.image, GrayHandling::kKeepGray, orientation);
  if (!left.ok()) return left.status();
  if (still_open) {
    if (absl::Status open = still_open(); !open.ok()) return open;
  }
  absl::StatusOr<cv::Mat> right =
      DecodeImage(request.right(), "right", limits.image, GrayHandling::kKeepGray, orientation);
  if (!right.ok()) return right.status();
  if (left->size() != right->size()) {
    return Invalid(absl::StrCat("right: size ", right->cols, "x", right->rows,
                                " differs from left ", left->cols, "x", left->rows));
  }
  const bool left_gray = left->channels() == 1, right_gray = right->channels() == 1;
  if (left_gray != right_gray) {
    return Invalid(absl::StrCat("left, right: one gray and one colour image (left is ",
                                left_gray ? "gray" : "colour", ", right is ",
                                right_gray ? "gray" : "colour", "); send both alike"));
  }
  if (left->depth() != right->depth()) {
    return Invalid("left, right: gray images of different bit depths (8 and 16); send both alike");
  }
  input->left_rgb = std::move(*left);
  input->right_rgb = std::move(*right);
  return absl::OkStatus();
}

// The VFM's view of a gray image: replicated to RGB without normalisation
// (16-bit values scaled to 8 bits, as x / 65535 and x / 255 agree).
cv::Mat GrayToVfmRgb(const cv::Mat& gray) {
  cv::Mat gray8 = gray;
  if (gray.depth() == CV_16U) gray.convertTo(gray8, CV_8U, 255.0 / 65535.0);
  cv::Mat rgb;
  cv::cvtColor(gray8, rgb, cv::COLOR_GRAY2RGB);
  return rgb;
}

// The geometry depth and points are computed with, from the calibration or
// the focal_baseline shortcut, checking that the two agree when both are set.
absl::Status PlanGeometry(const depth::v1::StereoRequest& request, const RequestLimits& limits,
                          int width, int height, ResponsePlan* plan,
                          std::shared_ptr<const RectificationTables>* tables) {
  if (request.has_calibration()) {
    absl::StatusOr<StereoCameraModel> model =
        ValidateCalibration(request.calibration(), width, height);
    if (!model.ok()) return model.status();
    if (model->rectified) {
      absl::StatusOr<RectifiedGeometry> geometry = RectifiedGeometryOf(*model, width, height);
      if (!geometry.ok()) return geometry.status();
      plan->rectification = *geometry;
    } else {
      absl::StatusOr<std::shared_ptr<const RectificationTables>> built =
          limits.rectifier ? limits.rectifier->Tables(*model, width, height)
                           : BuildRectificationTables(*model, width, height);
      if (!built.ok()) return built.status();
      *tables = *std::move(built);
      plan->rectification = (*tables)->geometry;
    }
    const RectifiedGeometry& g = *plan->rectification;
    wire::DisparityGeometry geometry;
    geometry.focal_baseline = g.fx * g.baseline;
    geometry.doffs = g.doffs;
    geometry.fx = g.fx;
    geometry.fy = g.fy;
    geometry.cx = g.cx;
    geometry.cy = g.cy;
    if (plan->focal_baseline > 0 &&
        std::abs(plan->focal_baseline - geometry.focal_baseline) >
            kFocalBaselineAgreement * geometry.focal_baseline) {
      return Invalid(absl::StrCat(
          "options.focal_baseline: ", plan->focal_baseline,
          " disagrees with the calibration's rectified f * |T| = ", geometry.focal_baseline,
          " (tolerance ", kFocalBaselineAgreement * 100, "%); send one of them"));
    }
    plan->geometry = geometry;
  } else if (plan->focal_baseline > 0) {
    wire::DisparityGeometry geometry;
    geometry.focal_baseline = plan->focal_baseline;
    plan->geometry = geometry;
  }
  if (plan->depth && !plan->geometry) {
    return Invalid("options.outputs: OUTPUT_DEPTH needs calibration or options.focal_baseline > 0");
  }
  if (plan->point_cloud && !(plan->geometry && plan->geometry->has_intrinsics())) {
    return Invalid(
        "options.outputs: OUTPUT_POINT_CLOUD needs calibration (options.focal_baseline has no "
        "focal length or principal point)");
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<PreparedStereo> PrepareStereo(const depth::v1::StereoRequest& request,
                                             const depth::v1::StereoOptions& options,
                                             const RequestLimits& limits,
                                             const std::function<absl::Status()>& still_open) {
  absl::StatusOr<ResponsePlan> plan = PlanResponse(options);
  if (!plan.ok()) return plan.status();
  if (options.iterations() > limits.max_iterations) {
    return absl::InvalidArgumentError(absl::StrCat(
        "options.iterations: ", options.iterations(), " exceeds the maximum ", limits.max_iterations));
  }
  if (!request.has_left()) return absl::InvalidArgumentError("left: missing");
  if (!request.has_right()) return absl::InvalidArgumentError("right: missing");

  PreparedStereo prepared;
  prepared.plan = *std::move(plan);
  ResponsePlan& p = prepared.plan;
  StereoInput& input = prepared.job.input;
  if (absl::Status s = DecodePair(request, limits, still_open, &input); !s.ok()) return s;
  const int width = input.left_rgb.cols, height = input.left_rgb.rows;
  if (options.max_disparity() > uint32_t(width)) {
    return Invalid(absl::StrCat("options.max_disparity: ", options.max_disparity(),
                                " exceeds the image width ", width));
  }
  if (absl::Status fits = CheckResponseFits(p.MapCount(), p.encoding, width, height,
                                            int64_t(request.tag().size()), limits);
      !fits.ok()) {
    return fits;
  }
  std::shared_ptr<const RectificationTables> tables;
  if (absl::Status s = PlanGeometry(request, limits, width, height, &p, &tables); !s.ok()) {
    return s;
  }

  if (request.has_mono_left() != request.has_mono_right()) {
    return absl::InvalidArgumentError(request.has_mono_left() ? "mono_right: missing (send both)"
                                                              : "mono_left: missing (send both)");
  }
  if (request.has_mono_left()) {
    absl::StatusOr<cv::Mat> ml = wire::DecodeMonoMap(request.mono_left(), "mono_left", width, height);
    if (!ml.ok()) return ml.status();
    absl::StatusOr<cv::Mat> mr =
        wire::DecodeMonoMap(request.mono_right(), "mono_right", width, height);
    if (!mr.ok()) return mr.status();
    input.mono_left = std::move(*ml);
    input.mono_right = std::move(*mr);
  }
  if (tables) {
    // Client mono maps were computed on the raw views: same tables.
    input.left_rgb = RectifyView(*tables, StereoView::kLeft, input.left_rgb);
    input.right_rgb = RectifyView(*tables, StereoView::kRight, input.right_rgb);
    if (!input.mono_left.empty()) {
      input.mono_left = RectifyView(*tables, StereoView::kLeft, input.mono_left);
      input.mono_right = RectifyView(*tables, StereoView::kRight, input.mono_right);
    }
  }
  if (input.left_rgb.channels() == 1) {
    prepared.job.vfm_left_rgb = GrayToVfmRgb(input.left_rgb);
    prepared.job.vfm_right_rgb = GrayToVfmRgb(input.right_rgb);
  }
  input.iterations =
      int(options.iterations() == 0 ? limits.default_iterations : options.iterations());
  input.min_iterations = int(limits.min_iterations);
  input.max_disparity = int(options.max_disparity());
  input.want_right_view = p.NeedsRightView();
  prepared.job.want_mono = p.mono_left || p.mono_right;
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

absl::StatusOr<depth::v1::Map> EncodeResponseMap(const cv::Mat& map,
                                                 depth::v1::MapEncoding encoding,
                                                 float png16_scale, absl::string_view name) {
  absl::StatusOr<depth::v1::Map> encoded = wire::EncodeMap(map, encoding, png16_scale);
  if (!encoded.ok()) {
    // The request was validated before any compute: what fails here is ours.
    return absl::InternalError(absl::StrCat("encoding ", name, ": ", encoded.status().message()));
  }
  return encoded;
}

absl::Status FillStereoResponse(const StereoJobResult& result, const ResponsePlan& plan,
                                depth::v1::StereoResponse* response) {
  const StereoOutput& out = result.output;
  cv::Mat disparity = out.disparity;
  if (plan.min_confidence > 0) {
    if (out.stereo_confidence.size() != disparity.size()) {
      return absl::InternalError(
          "the stereo engine returned no stereo confidence for options.min_confidence");
    }
    MaskBelowConfidence(out.stereo_confidence, plan.min_confidence, &disparity);
  }
  const bool geometric = plan.geometry && !disparity.empty();
  auto put = [&](bool wanted, const cv::Mat& map, const char* name,
                 depth::v1::Map* (depth::v1::StereoResponse::*field)())
      -> absl::Status {
    if (!wanted || map.empty()) return absl::OkStatus();
    absl::StatusOr<depth::v1::Map> encoded =
        EncodeResponseMap(map, plan.encoding, plan.png16_scale, name);
    if (!encoded.ok()) return encoded.status();
    *(response->*field)() = *std::move(encoded);
    return absl::OkStatus();
  };
  using R = depth::v1::StereoResponse;
  for (absl::Status s : {
           put(plan.disparity, disparity, "disparity", &R::mutable_disparity),
           put(plan.confidence, out.confidence, "confidence", &R::mutable_confidence),
           put(plan.scaled_mono_left, out.scaled_mono_left, "scaled_mono_left", &R::mutable_scaled_mono_left),
           put(plan.scaled_mono_right, out.scaled_mono_right, "scaled_mono_right", &R::mutable_scaled_mono_right),
           put(plan.mono_left, result.mono_left, "mono_left", &R::mutable_mono_left),
           put(plan.mono_right, result.mono_right, "mono_right", &R::mutable_mono_right),
           put(plan.depth && geometric,
               plan.depth && geometric ? wire::DepthMap(disparity, *plan.geometry) : cv::Mat(),
               "depth", &R::mutable_depth),
           put(plan.point_cloud && geometric,
               plan.point_cloud && geometric ? wire::PointCloud(disparity, *plan.geometry) : cv::Mat(),
               "point_cloud", &R::mutable_point_cloud),
           put(plan.disparity_right, out.disparity_right, "disparity_right", &R::mutable_disparity_right),
           put(plan.stereo_confidence, out.stereo_confidence, "stereo_confidence", &R::mutable_stereo_confidence),
       }) {
    if (!s.ok()) return s;
  }
  if (plan.rectification) ToProto(*plan.rectification, response->mutable_rectification());
  response->set_iterations_run(uint32_t(out.iterations_run));
  response->set_budget_cut(out.budget_cut);
  response->set_inference_scale(result.inference_scale);
  return absl::OkStatus();
}

}  // namespace depth::server
