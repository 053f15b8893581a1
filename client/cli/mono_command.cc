#include "client/cli/mono_command.h"

#include <cstdio>

#include <opencv2/imgcodecs.hpp>

#include "absl/strings/str_cat.h"
#include "client/cli/stereo_outputs.h"
#include "client/file_bytes.h"
#include "client/map_io.h"

namespace depth::client::cli {

absl::Status RunMono(const MonoCommandOptions& options) {
  absl::StatusOr<v1::Image> image = ReadEncodedImage(options.image_path);
  if (!image.ok()) return image.status();
  absl::StatusOr<std::unique_ptr<DepthClient>> client = DepthClient::Create(options.client);
  if (!client.ok()) return client.status();
  MonoCallOptions call = options.call;
  if (call.tag.empty()) call.tag = "mono";
  absl::StatusOr<MonoResult> result = (*client)->EstimateMono(*image, call);
  if (!result.ok()) return result.status();
  if (absl::Status s = MakeDirectory(options.out_dir); !s.ok()) return s;
  if (absl::Status s = WritePfm(options.out_dir + "/mono.pfm", result->mono); !s.ok()) return s;
  ColorizeOptions colors;
  colors.nonpositive_invalid = false;  // 0 is the farthest point, not a hole.
  const std::string color_path = options.out_dir + "/mono_color.png";
  if (!cv::imwrite(color_path, Colorize(result->mono, colors))) {
    return absl::InternalError(absl::StrCat("cannot write ", color_path));
  }
  const v1::MonoResponse& r = result->response;
  std::printf("size=%dx%d engine=%s raw_min=%g raw_max=%g total_ms=%.1f\n", result->mono.cols,
              result->mono.rows, r.vfm_model().engine().c_str(), r.raw_min(), r.raw_max(),
              r.timings().total_ms());
  return absl::OkStatus();
}

}  // namespace depth::client::cli
