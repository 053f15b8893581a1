// Temporal warm start of one stream: the last computed frame's engine state
// (its low-resolution disparity) is handed to the next frame, unless the
// client reset it, the frame runs at another inference scale (a map of
// another size and unit), or the scene changed: the mean absolute difference
// of the frames' 1/8-size gray thumbnails exceeds a threshold (a cut, a
// sudden pan), where refining from the old state would cost more iterations
// than a cold start.
//
// Not thread-safe: the stream session holds it under its lock; Thumbnail is
// a pure function to call outside that lock.
#ifndef DEPTH_SERVER_SERVICE_WARM_START_H_
#define DEPTH_SERVER_SERVICE_WARM_START_H_

#include <opencv2/core/mat.hpp>

namespace depth::server {

class WarmStart {
 public:
  struct Options {
    // Mean thumbnail difference in gray levels (0-255) above which the scene
    // counts as changed.
    double scene_change_gray_levels = 12.0;
  };

  WarmStart() : WarmStart(Options{}) {}
  explicit WarmStart(const Options& options) : options_(options) {}

  // The small gray copy of a frame's left view (RGB, or gray of 8 or 16
  // bits) the scene test compares.
  static cv::Mat Thumbnail(const cv::Mat& image);

  // The state to refine a frame from, or an empty Mat to start it cold (the
  // remembered state is then forgotten).
  cv::Mat StateFor(const cv::Mat& thumbnail, float inference_scale, bool reset);

  // Remembers a computed frame's state.
  void Remember(cv::Mat disparity_low, float inference_scale, cv::Mat thumbnail);

 private:
  bool SceneChanged(const cv::Mat& thumbnail) const;

  const Options options_;
  cv::Mat disparity_low_;
  // The inference scale and thumbnail of the frame that left disparity_low_.
  float inference_scale_ = 1;
  cv::Mat thumbnail_;
};

}  // namespace depth::server

#endif  // DEPTH_SERVER_SERVICE_WARM_START_H_
