// Synthetic calibrated stereo scenes for geometry tests: a textured plane
// Z = plane_z (in the raw left camera's frame) seen by two cameras with
// distortion, rendered by inverse mapping (each output pixel's ray is
// intersected with the plane and the texture sampled there).
#ifndef DEPTH_TESTS_SERVER_CODEC_SYNTHETIC_STEREO_H_
#define DEPTH_TESTS_SERVER_CODEC_SYNTHETIC_STEREO_H_

#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "depth/v1/depth_service.pb.h"

namespace depth::server::testing {

struct SyntheticRig {
  cv::Matx33d k_left{300, 0, 162, 0, 301, 118, 0, 0, 1};
  cv::Matx33d k_right{305, 0, 158, 0, 304, 122, 0, 0, 1};
  std::vector<double> d_left{-0.12, 0.03, 0.001, -0.0015, 0};
  std::vector<double> d_right{-0.10, 0.02, -0.001, 0.001, 0};
  cv::Vec3d rotation_vector{0.01, -0.02, 0.005};
  cv::Vec3d translation{-0.1, 0.002, 0.001};  // metres
  int width = 320, height = 240;
  // What Proto() says; EQUIDISTANT renders through OpenCV's fisheye model.
  depth::v1::DistortionModel distortion_model = depth::v1::DISTORTION_MODEL_UNSPECIFIED;

  // A wide-angle fisheye pair (about 120 degrees across), k1..k4.
  static SyntheticRig Fisheye() {
    SyntheticRig rig;
    rig.k_left = cv::Matx33d(150, 0, 161, 0, 150.5, 119, 0, 0, 1);
    rig.k_right = cv::Matx33d(151, 0, 158, 0, 151, 121, 0, 0, 1);
    rig.d_left = {0.04, -0.012, 0.003, -0.0008};
    rig.d_right = {0.035, -0.01, 0.002, -0.0005};
    rig.distortion_model = depth::v1::DISTORTION_MODEL_EQUIDISTANT;
    return rig;
  }

  bool fisheye() const { return distortion_model == depth::v1::DISTORTION_MODEL_EQUIDISTANT; }

  cv::Matx33d Rotation() const {
    cv::Matx33d r;
    cv::Rodrigues(rotation_vector, r);
    return r;
  }

  depth::v1::StereoCalibration Proto() const {
    depth::v1::StereoCalibration c;
    auto set = [this](const cv::Matx33d& k, const std::vector<double>& d,
                      depth::v1::CameraIntrinsics* out) {
      out->set_distortion_model(distortion_model);
      out->set_fx(k(0, 0));
      out->set_fy(k(1, 1));
      out->set_cx(k(0, 2));
      out->set_cy(k(1, 2));
      for (double v : d) out->add_distortion(v);
    };
    set(k_left, d_left, c.mutable_left());
    set(k_right, d_right, c.mutable_right());
    const cv::Matx33d r = Rotation();
    for (double v : r.val) c.add_rotation(v);
    for (int i = 0; i < 3; ++i) c.add_translation(translation[i]);
    return c;
  }
};

// Smoothed noise, 8-bit RGB: the plane's texture, `texels_per_metre` dense.
inline cv::Mat PlaneTexture(int seed = 7) {
  cv::Mat noise(1200, 1200, CV_8UC3);
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::UNIFORM, 0, 256);
  cv::GaussianBlur(noise, noise, cv::Size(0, 0), 1.2);
  return noise;
}
inline constexpr double kTexelsPerMetre = 400;

// Samples the texture at plane coordinates (X, Y) per pixel.
inline cv::Mat SampleTexture(const cv::Mat& texture, const cv::Mat& plane_x, const cv::Mat& plane_y) {
  cv::Mat u = plane_x * kTexelsPerMetre + texture.cols / 2.0;
  cv::Mat v = plane_y * kTexelsPerMetre + texture.rows / 2.0;
  cv::Mat out;
  cv::remap(texture, out, u, v, cv::INTER_LINEAR, cv::BORDER_REFLECT);
  return out;
}

// Normalised undistorted rays (x, y, 1) of every pixel of a raw camera.
inline std::vector<cv::Point2d> PixelRays(const cv::Matx33d& k, const std::vector<double>& d,
                                          bool fisheye, int width, int height) {
  std::vector<cv::Point2d> pixels;
  pixels.reserve(size_t(width) * height);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) pixels.emplace_back(x, y);
  }
  std::vector<cv::Point2d> rays;
  if (fisheye) {
    cv::fisheye::undistortPoints(pixels, rays, k, d);
  } else {
    cv::undistortPoints(pixels, rays, k, d);
  }
  return rays;
}

// Renders the raw views of the plane Z = plane_z (left camera frame).
inline void RenderRawPair(const SyntheticRig& rig, double plane_z, const cv::Mat& texture,
                          cv::Mat* left, cv::Mat* right) {
  const int w = rig.width, h = rig.height;
  cv::Mat lx(h, w, CV_32F), ly(h, w, CV_32F), rx(h, w, CV_32F), ry(h, w, CV_32F);
  const std::vector<cv::Point2d> left_rays = PixelRays(rig.k_left, rig.d_left, rig.fisheye(), w, h);
  for (int i = 0; i < w * h; ++i) {
    lx.at<float>(i) = float(left_rays[i].x * plane_z);
    ly.at<float>(i) = float(left_rays[i].y * plane_z);
  }
  // x_right = R x_left + T, so x_left = R^T (s r - T) on the plane's z.
  const cv::Matx33d rt = rig.Rotation().t();
  const cv::Vec3d rt_t = rt * rig.translation;
  const std::vector<cv::Point2d> right_rays = PixelRays(rig.k_right, rig.d_right, rig.fisheye(), w, h);
  for (int i = 0; i < w * h; ++i) {
    const cv::Vec3d r = rt * cv::Vec3d(right_rays[i].x, right_rays[i].y, 1.0);
    const double s = (plane_z + rt_t[2]) / r[2];
    const cv::Vec3d p = s * r - rt_t;
    rx.at<float>(i) = float(p[0]);
    ry.at<float>(i) = float(p[1]);
  }
  *left = SampleTexture(texture, lx, ly);
  *right = SampleTexture(texture, rx, ry);
}

// Depth of that plane seen from rectified left pixel (x, y), given the
// rectification's R1 and P1: Z_rect along the pixel's ray.
inline double RectifiedPlaneDepth(const cv::Matx33d& r1, const cv::Matx34d& p1, double plane_z,
                                  double x, double y) {
  const cv::Vec3d ray((x - p1(0, 2)) / p1(0, 0), (y - p1(1, 2)) / p1(1, 1), 1.0);
  const cv::Vec3d raw = r1.t() * ray;
  return plane_z / raw[2];
}

// A rectified rig (no distortion, R = I, principal points doffs apart) and
// its views of the fronto-parallel plane Z = plane_z.
struct RectifiedRig {
  double f = 300, cx_left = 150, cx_right = 162, cy = 120, baseline = 0.1;
  int width = 320, height = 240;

  depth::v1::StereoCalibration Proto() const {
    depth::v1::StereoCalibration c;
    for (auto [cam, cx] : {std::pair{c.mutable_left(), cx_left}, std::pair{c.mutable_right(), cx_right}}) {
      cam->set_fx(f);
      cam->set_fy(f);
      cam->set_cx(cx);
      cam->set_cy(cy);
    }
    c.add_translation(-baseline);
    c.add_translation(0);
    c.add_translation(0);
    c.set_rectified(true);
    return c;
  }

  void Render(double plane_z, const cv::Mat& texture, cv::Mat* left, cv::Mat* right) const {
    cv::Mat lx(height, width, CV_32F), ly(height, width, CV_32F), rx(height, width, CV_32F);
    for (int y = 0; y < height; ++y) {
      for (int x = 0; x < width; ++x) {
        lx.at<float>(y, x) = float((x - cx_left) * plane_z / f);
        ly.at<float>(y, x) = float((y - cy) * plane_z / f);
        rx.at<float>(y, x) = float((x - cx_right) * plane_z / f + baseline);
      }
    }
    *left = SampleTexture(texture, lx, ly);
    *right = SampleTexture(texture, rx, ly);
  }
};

}  // namespace depth::server::testing

#endif  // DEPTH_TESTS_SERVER_CODEC_SYNTHETIC_STEREO_H_
