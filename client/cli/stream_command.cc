#include "client/cli/stream_command.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <map>
#include <mutex>
#include <thread>

#include <opencv2/core.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/time/time.h"
#include "client/cli/frame_source.h"
#include "client/cli/progress.h"
#include "client/cli/stereo_outputs.h"
#include "client/depth_client.h"
#include "client/left_view_colors.h"

namespace depth::client::cli {
namespace {

absl::StatusOr<std::unique_ptr<FrameSource>> OpenSource(const StreamCommandOptions& o) {
  const int sources = (!o.left_glob.empty() || !o.right_glob.empty()) + !o.video_path.empty() +
                      (!o.left_video_path.empty() || !o.right_video_path.empty());
  if (sources != 1) {
    return absl::InvalidArgumentError(
        "give exactly one source: --left_glob and --right_glob, --video, or "
        "--left_video and --right_video");
  }
  if (!o.video_path.empty()) return OpenSideBySideVideo(o.video_path);
  if (!o.left_video_path.empty()) return OpenVideoPair(o.left_video_path, o.right_video_path);
  return OpenImageGlobs(o.left_glob, o.right_glob);
}

// Fills the unset bounds of `colors` from a disparity map's valid pixels.
void FixColorRange(const cv::Mat& disparity, ColorizeOptions& colors) {
  if (disparity.empty()) return;
  double lo = 0, hi = 0;
  cv::minMaxLoc(disparity, &lo, &hi, nullptr, nullptr, disparity > 0);
  if (!colors.min_value) colors.min_value = static_cast<float>(lo);
  if (!colors.max_value) colors.max_value = static_cast<float>(hi);
}

// The colours of a point cloud answered for the frame whose left image is `left`.
absl::Status LeftColors(const std::optional<v1::Image>& left, const StereoResult& result,
                        LeftViewColors& converter, cv::Mat* colors) {
  if (!left) {
    return absl::InternalError(
        absl::StrCat("answer tagged '", result.response.tag(), "' matches no frame sent"));
  }
  absl::StatusOr<cv::Mat> bgr = DecodeImageBgr(*left, "left");
  if (!bgr.ok()) return bgr.status();
  absl::StatusOr<cv::Mat> in_frame = converter.InMapFrame(*bgr, result.rectification);
  if (!in_frame.ok()) return in_frame.status();
  *colors = *std::move(in_frame);
  return absl::OkStatus();
}

}  // namespace

absl::Status RunStream(const StreamCommandOptions& options) {
  absl::StatusOr<std::unique_ptr<FrameSource>> source = OpenSource(options);
  if (!source.ok()) return source.status();
  absl::StatusOr<std::unique_ptr<DepthClient>> client = DepthClient::Create(options.client);
  if (!client.ok()) return client.status();
  StreamOptions stream_options = options.stream;
  stream_options.on_resume = [](const ResumeEvent& event) {
    std::fprintf(stderr,
                 "depthctl: stream resumed (reconnect %d, %.0f ms) after %s; re-sent %zu "
                 "frames, %zu answered as dropped\n",
                 event.reconnect, absl::ToDoubleMilliseconds(event.took),
                 event.lost.ToString().c_str(), event.resent, event.dropped);
  };
  absl::StatusOr<std::unique_ptr<StereoStream>> stream = (*client)->OpenStream(stream_options);
  if (!stream.ok()) return stream.status();

  StereoCallOptions call = options.call;
  if (options.calibration) call.calibration = options.calibration->calibration;
  if (call.stereo.outputs().empty()) SetOutputs(DefaultStereoOutputs(call), &call.stereo);
  const bool wants_points =
      std::find(call.stereo.outputs().begin(), call.stereo.outputs().end(),
                v1::OUTPUT_POINT_CLOUD) != call.stereo.outputs().end();
  GeometryFiles geometry;
  geometry.depth_in_metres = options.calibration && options.calibration->length_unit == kMetres;
  LeftViewColors left_colors(call.calibration);
  // Left images of the frames in flight, by tag, for the point clouds' colours.
  std::mutex left_images_mu;
  std::map<std::string, v1::Image> left_images;

  const auto start = std::chrono::steady_clock::now();
  // The writer feeds frames while this thread reads answers, so that the
  // window stays full.
  absl::Status write_status;
  std::thread writer([&] {
    for (int64_t i = 0; options.max_frames == 0 || i < options.max_frames; ++i) {
      absl::StatusOr<std::optional<StereoFrame>> frame = (*source)->Next();
      if (!frame.ok()) write_status = frame.status();
      if (!frame.ok() || !frame->has_value()) break;
      (*frame)->tag = absl::StrFormat("%06d", i);
      if (wants_points) {
        std::lock_guard<std::mutex> lock(left_images_mu);
        left_images[(*frame)->tag] = (*frame)->left;
      }
      // A failed Write means the call ended: Finish reports why.
      if (!(*stream)->Write(**frame, call).ok()) break;
    }
    (*stream)->WritesDone().IgnoreError();
  });

  absl::Status read_status;
  ColorizeOptions colors = options.colors;
  int64_t frames = 0, dropped = 0;
  {
    const int64_t total = options.max_frames > 0 && (*source)->size() > 0
                              ? std::min(options.max_frames, (*source)->size())
                              : std::max(options.max_frames, (*source)->size());
    ProgressBar progress("stream", total);
    while (true) {
      absl::StatusOr<std::optional<StereoResult>> result = (*stream)->Read();
      if (result.ok() && !result->has_value()) break;
      absl::Status status = result.status();
      if (result.ok()) {
        const StereoResult& r = **result;
        std::optional<v1::Image> left;
        if (wants_points) {
          std::lock_guard<std::mutex> lock(left_images_mu);
          if (auto it = left_images.find(r.response.tag()); it != left_images.end()) {
            left = std::move(it->second);
            left_images.erase(it);
          }
        }
        if (r.response.dropped()) {
          ++dropped;
        } else {
          if (!colors.min_value || !colors.max_value) FixColorRange(r.disparity, colors);
          if (!r.point_cloud.empty()) {
            status = LeftColors(left, r, left_colors, &geometry.left_colors);
          }
          if (status.ok()) {
            status = WriteStereoOutputs(r, absl::StrFormat("%s/%06d", options.out_dir, frames),
                                        colors, geometry)
                         .status();
          }
        }
      }
      if (!status.ok() && read_status.ok()) {
        read_status = status;
        (*stream)->Cancel();  // Unblocks the writer.
      }
      ++frames;
      progress.Update(frames);
    }
  }
  writer.join();
  const absl::Status finish_status = (*stream)->Finish();
  if (!write_status.ok()) return write_status;
  if (!read_status.ok()) return read_status;
  if (!finish_status.ok()) return finish_status;
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("frames=%lld fps=%.2f dropped=%lld reconnects=%d\n",
              static_cast<long long>(frames), seconds > 0 ? frames / seconds : 0.0,
              static_cast<long long>(dropped), (*stream)->reconnects());
  return absl::OkStatus();
}

}  // namespace depth::client::cli
