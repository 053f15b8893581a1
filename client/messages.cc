#include "client/messages.h"

#include <algorithm>
#include <utility>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "client/file_bytes.h"
#include "proto/wire/image_codec.h"
#include "proto/wire/map_codec.h"

namespace depth::client {

namespace {

StereoFrame FrameOf(v1::Image left, v1::Image right) {
  StereoFrame frame;
  frame.left = std::move(left);
  frame.right = std::move(right);
  return frame;
}

}  // namespace

absl::StatusOr<StereoFrame> StereoFrameFromMats(const cv::Mat& left, const cv::Mat& right) {
  absl::StatusOr<v1::Image> left_image = wire::EncodeImage(left);
  if (!left_image.ok()) return left_image.status();
  absl::StatusOr<v1::Image> right_image = wire::EncodeImage(right);
  if (!right_image.ok()) return right_image.status();
  return FrameOf(*std::move(left_image), *std::move(right_image));
}

absl::StatusOr<StereoFrame> StereoFrameFromFiles(const std::string& left_path,
                                                 const std::string& right_path) {
  absl::StatusOr<v1::Image> left_image = ReadEncodedImage(left_path);
  if (!left_image.ok()) return left_image.status();
  absl::StatusOr<v1::Image> right_image = ReadEncodedImage(right_path);
  if (!right_image.ok()) return right_image.status();
  return FrameOf(*std::move(left_image), *std::move(right_image));
}

std::vector<v1::Output> AllStereoOutputs() {
  return {v1::OUTPUT_DISPARITY,         v1::OUTPUT_CONFIDENCE,
          v1::OUTPUT_SCALED_MONO_LEFT,  v1::OUTPUT_SCALED_MONO_RIGHT,
          v1::OUTPUT_MONO_LEFT,         v1::OUTPUT_MONO_RIGHT};
}

std::string OutputName(v1::Output output) {
  return absl::AsciiStrToLower(absl::StripPrefix(v1::Output_Name(output), "OUTPUT_"));
}

absl::StatusOr<std::vector<v1::Output>> ParseOutputNames(const std::string& names) {
  std::vector<v1::Output> outputs;
  for (absl::string_view name : absl::StrSplit(names, ',', absl::SkipWhitespace())) {
    name = absl::StripAsciiWhitespace(name);
    v1::Output output = v1::OUTPUT_UNSPECIFIED;
    if (!v1::Output_Parse(absl::StrCat("OUTPUT_", absl::AsciiStrToUpper(name)), &output) ||
        output == v1::OUTPUT_UNSPECIFIED) {
      std::vector<std::string> known;
      for (int value = v1::Output_MIN + 1; value <= v1::Output_MAX; ++value) {
        if (v1::Output_IsValid(value)) known.push_back(OutputName(v1::Output(value)));
      }
      return absl::InvalidArgumentError(absl::StrCat("unknown output '", name, "' (known: ",
                                                     absl::StrJoin(known, ", "), ")"));
    }
    if (std::find(outputs.begin(), outputs.end(), output) != outputs.end()) {
      return absl::InvalidArgumentError(absl::StrCat("output '", name, "' given twice"));
    }
    outputs.push_back(output);
  }
  if (outputs.empty()) return absl::InvalidArgumentError("no output names given");
  return outputs;
}

void SetOutputs(const std::vector<v1::Output>& outputs, v1::StereoOptions* options) {
  options->clear_outputs();
  options->mutable_outputs()->Add(outputs.begin(), outputs.end());
}

absl::StatusOr<v1::StereoRequest> MakeStereoRequest(const StereoFrame& frame,
                                                    const StereoCallOptions& options) {
  v1::StereoRequest request;
  request.set_tag(frame.tag);
  *request.mutable_left() = frame.left;
  *request.mutable_right() = frame.right;
  request.set_reset_temporal_state(frame.reset_temporal_state);
  if (frame.mono_left.empty() != frame.mono_right.empty()) {
    return absl::InvalidArgumentError("give both mono maps or none");
  }
  if (!frame.mono_left.empty()) {
    absl::StatusOr<v1::MonoMap> left = wire::EncodeMonoMap(frame.mono_left);
    if (!left.ok()) return left.status();
    absl::StatusOr<v1::MonoMap> right = wire::EncodeMonoMap(frame.mono_right);
    if (!right.ok()) return right.status();
    *request.mutable_mono_left() = *std::move(left);
    *request.mutable_mono_right() = *std::move(right);
  }
  *request.mutable_options() = options.stereo;
  if (options.calibration) *request.mutable_calibration() = *options.calibration;
  request.set_model(options.model);
  return request;
}

absl::StatusOr<StereoResult> DecodeStereoResponse(v1::StereoResponse response) {
  StereoResult result;
  const std::pair<const v1::Map*, cv::Mat*> maps[] = {
      {&response.disparity(), &result.disparity},
      {&response.confidence(), &result.confidence},
      {&response.scaled_mono_left(), &result.scaled_mono_left},
      {&response.scaled_mono_right(), &result.scaled_mono_right},
      {&response.mono_left(), &result.mono_left},
      {&response.mono_right(), &result.mono_right},
      {&response.depth(), &result.depth},
      {&response.point_cloud(), &result.point_cloud},
      {&response.disparity_right(), &result.disparity_right},
      {&response.stereo_confidence(), &result.stereo_confidence},
  };
  for (const auto& [wire, mat] : maps) {
    absl::StatusOr<cv::Mat> decoded = wire::DecodeMap(*wire);
    if (!decoded.ok()) return decoded.status();
    *mat = *std::move(decoded);
  }
  if (response.has_rectification()) result.rectification = response.rectification();
  result.response = std::move(response);
  return result;
}

absl::StatusOr<MonoResult> DecodeMonoResponse(v1::MonoResponse response) {
  absl::StatusOr<cv::Mat> mono = wire::DecodeMap(response.mono());
  if (!mono.ok()) return mono.status();
  return MonoResult{*std::move(mono), std::move(response)};
}

}  // namespace depth::client
