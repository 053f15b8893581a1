// Rectification cost per frame: building the remap tables (stereoRectify +
// initUndistortRectifyMap for both views, what a cache miss costs) versus
// remapping both views with cached tables (a hit), for fixed-point CV_16SC2
// tables (what the server uses) and float CV_32FC1 ones. Prints key=value
// lines.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <functional>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "server/codec/calibration.h"
#include "server/codec/rectifier.h"

namespace {

using depth::server::StereoCameraModel;

// Median milliseconds of `runs` calls.
double MedianMs(int runs, const std::function<void()>& fn) {
  std::vector<double> ms;
  for (int i = 0; i < runs; ++i) {
    const auto start = std::chrono::steady_clock::now();
    fn();
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
                     .count());
  }
  std::nth_element(ms.begin(), ms.begin() + ms.size() / 2, ms.end());
  return ms[ms.size() / 2];
}

// OpenCV's sample stereo camera (left_intrinsics.yml-like), 640x480.
depth::v1::StereoCalibration SampleCalibration() {
  depth::v1::StereoCalibration c;
  for (auto* camera : {c.mutable_left(), c.mutable_right()}) {
    camera->set_fx(535.9);
    camera->set_fy(535.9);
    camera->set_cx(342.3);
    camera->set_cy(235.6);
    for (double d : {-0.266, -0.0386, 0.00178, -0.00028, 0.238}) camera->add_distortion(d);
  }
  cv::Matx33d r;
  cv::Rodrigues(cv::Vec3d(0.004, 0.01, -0.003), r);
  for (double v : r.val) c.add_rotation(v);
  for (double t : {-0.0333, 0.0003, 0.0001}) c.add_translation(t);
  return c;
}

}  // namespace

int main() {
  const int width = 640, height = 480, runs = 50;
  cv::setNumThreads(1);  // one request's share of a worker
  absl::StatusOr<StereoCameraModel> model =
      depth::server::ValidateCalibration(SampleCalibration(), width, height);
  if (!model.ok()) {
    std::fprintf(stderr, "%s\n", model.status().ToString().c_str());
    return 1;
  }
  cv::Mat left(height, width, CV_8UC3), right(height, width, CV_8UC3);
  cv::randu(left, 0, 255);
  cv::randu(right, 0, 255);

  const double validate_ms = MedianMs(runs, [&] {
    (void)depth::server::ValidateCalibration(SampleCalibration(), width, height);
  });
  const double build_fixed_ms = MedianMs(runs, [&] {
    (void)depth::server::BuildRectificationTables(*model, width, height);
  });
  auto tables = *depth::server::BuildRectificationTables(*model, width, height);
  const double remap_fixed_ms = MedianMs(runs, [&] {
    (void)depth::server::RectifyView(*tables, depth::server::StereoView::kLeft, left);
    (void)depth::server::RectifyView(*tables, depth::server::StereoView::kRight, right);
  });

  // The same with CV_32FC1 tables.
  const depth::server::RectifiedGeometry& g = tables->geometry;
  cv::Mat lx, ly, rx, ry;
  const double build_float_ms = MedianMs(runs, [&] {
    (void)depth::server::RectifiedGeometryOf(*model, width, height);
    cv::initUndistortRectifyMap(cv::Mat(model->k_left), model->d_left, cv::Mat(g.r1), cv::Mat(g.p1),
                                cv::Size(width, height), CV_32FC1, lx, ly);
    cv::initUndistortRectifyMap(cv::Mat(model->k_right), model->d_right, cv::Mat(g.r2),
                                cv::Mat(g.p2), cv::Size(width, height), CV_32FC1, rx, ry);
  });
  cv::Mat out_l, out_r;
  const double remap_float_ms = MedianMs(runs, [&] {
    cv::remap(left, out_l, lx, ly, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
    cv::remap(right, out_r, rx, ry, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  });
  // What the 1/32-pixel fixed-point positions change in the output.
  const cv::Mat fixed_l = depth::server::RectifyView(*tables, depth::server::StereoView::kLeft, left);
  const double max_abs_diff = cv::norm(fixed_l, out_l, cv::NORM_INF);

  // Through the shared cache: a hit is a lookup plus the remaps.
  depth::server::Rectifier rectifier({});
  (void)rectifier.Tables(*model, width, height);
  const double cached_frame_ms = MedianMs(runs, [&] {
    auto t = *rectifier.Tables(*model, width, height);
    (void)depth::server::RectifyView(*t, depth::server::StereoView::kLeft, left);
    (void)depth::server::RectifyView(*t, depth::server::StereoView::kRight, right);
  });

  std::printf("frame=%dx%d\nthreads=1\nruns=%d\n", width, height, runs);
  std::printf("validate_ms=%.4f\n", validate_ms);
  std::printf("build_tables_16sc2_ms=%.3f\n", build_fixed_ms);
  std::printf("remap_pair_16sc2_ms=%.3f\n", remap_fixed_ms);
  std::printf("build_tables_32fc1_ms=%.3f\n", build_float_ms);
  std::printf("remap_pair_32fc1_ms=%.3f\n", remap_float_ms);
  std::printf("uncached_frame_ms=%.3f\n", build_fixed_ms + remap_fixed_ms);
  std::printf("cached_frame_ms=%.3f\n", cached_frame_ms);
  std::printf("table_bytes=%zu\n", tables->bytes());
  std::printf("fixed_vs_float_max_abs_diff=%.0f\n", max_abs_diff);
  return 0;
}
