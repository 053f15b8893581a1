#include "client/cli/frame_source.h"

#include <glob.h>

#include <algorithm>
#include <utility>
#include <vector>

#include <opencv2/videoio.hpp>

#include "absl/strings/str_cat.h"

namespace depth::client::cli {

std::vector<std::string> SortedMatches(const std::string& pattern) {
  glob_t matches{};
  std::vector<std::string> paths;
  if (glob(pattern.c_str(), 0, nullptr, &matches) == 0) {
    paths.assign(matches.gl_pathv, matches.gl_pathv + matches.gl_pathc);
  }
  globfree(&matches);
  std::sort(paths.begin(), paths.end());
  return paths;
}

namespace {

class ImageFileSource : public FrameSource {
 public:
  ImageFileSource(std::vector<std::string> left, std::vector<std::string> right)
      : left_(std::move(left)), right_(std::move(right)) {}

  absl::StatusOr<std::optional<StereoFrame>> Next() override {
    if (next_ == left_.size()) return std::nullopt;
    absl::StatusOr<StereoFrame> frame = StereoFrameFromFiles(left_[next_], right_[next_]);
    if (!frame.ok()) return frame.status();
    ++next_;
    return *std::move(frame);
  }

  int64_t size() const override { return static_cast<int64_t>(left_.size()); }

 private:
  const std::vector<std::string> left_;
  const std::vector<std::string> right_;
  size_t next_ = 0;
};

absl::StatusOr<std::unique_ptr<cv::VideoCapture>> OpenVideo(const std::string& path) {
  auto capture = std::make_unique<cv::VideoCapture>(path);
  if (!capture->isOpened()) return absl::NotFoundError(absl::StrCat("cannot open video ", path));
  return capture;
}

// Raw frames of one side-by-side video (right_ null) or of two videos.
class VideoSource : public FrameSource {
 public:
  VideoSource(std::unique_ptr<cv::VideoCapture> left, std::unique_ptr<cv::VideoCapture> right)
      : left_(std::move(left)), right_(std::move(right)) {}

  absl::StatusOr<std::optional<StereoFrame>> Next() override {
    cv::Mat left, right;
    if (!left_->read(left)) return std::nullopt;
    if (right_ == nullptr) {
      const int half = left.cols / 2;
      right = left.colRange(half, 2 * half);
      left = left.colRange(0, half);
    } else if (!right_->read(right)) {
      return std::nullopt;
    }
    absl::StatusOr<StereoFrame> frame = StereoFrameFromMats(left, right);
    if (!frame.ok()) return frame.status();
    return *std::move(frame);
  }

  int64_t size() const override {
    const double count = left_->get(cv::CAP_PROP_FRAME_COUNT);
    return count > 0 ? static_cast<int64_t>(count) : 0;
  }

 private:
  std::unique_ptr<cv::VideoCapture> left_;
  std::unique_ptr<cv::VideoCapture> right_;
};

}  // namespace

absl::StatusOr<std::unique_ptr<FrameSource>> OpenImageGlobs(const std::string& left_glob,
                                                            const std::string& right_glob) {
  std::vector<std::string> left = SortedMatches(left_glob);
  std::vector<std::string> right = SortedMatches(right_glob);
  if (left.empty()) return absl::InvalidArgumentError(absl::StrCat("no file matches ", left_glob));
  if (left.size() != right.size()) {
    return absl::InvalidArgumentError(absl::StrCat(left_glob, " matches ", left.size(),
                                                   " files but ", right_glob, " matches ",
                                                   right.size()));
  }
  return std::make_unique<ImageFileSource>(std::move(left), std::move(right));
}

absl::StatusOr<std::unique_ptr<FrameSource>> OpenSideBySideVideo(const std::string& path) {
  absl::StatusOr<std::unique_ptr<cv::VideoCapture>> video = OpenVideo(path);
  if (!video.ok()) return video.status();
  return std::make_unique<VideoSource>(*std::move(video), nullptr);
}

absl::StatusOr<std::unique_ptr<FrameSource>> OpenVideoPair(const std::string& left_path,
                                                           const std::string& right_path) {
  absl::StatusOr<std::unique_ptr<cv::VideoCapture>> left = OpenVideo(left_path);
  if (!left.ok()) return left.status();
  absl::StatusOr<std::unique_ptr<cv::VideoCapture>> right = OpenVideo(right_path);
  if (!right.ok()) return right.status();
  return std::make_unique<VideoSource>(*std::move(left), *std::move(right));
}

}  // namespace depth::client::cli
