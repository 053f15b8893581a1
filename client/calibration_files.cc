#include "client/calibration_files.h"

#include <cmath>
#include <map>
#include <regex>
#include <vector>

#include <opencv2/core.hpp>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "client/file_bytes.h"

namespace depth::client {
namespace {

// OpenCV's distortion vectors: k1 k2 p1 p2 [k3 [k4 k5 k6]].
bool IsDistortionLength(int n) { return n == 0 || n == 4 || n == 5 || n == 8; }

absl::StatusOr<std::vector<double>> Values(const cv::Mat& m, const std::string& name) {
  if (m.empty()) return std::vector<double>();
  if (m.channels() != 1) return absl::InvalidArgumentError(absl::StrCat(name, ": not a matrix"));
  cv::Mat doubles;
  m.reshape(1, 1).convertTo(doubles, CV_64F);
  std::vector<double> values(doubles.begin<double>(), doubles.end<double>());
  for (double v : values) {
    if (!std::isfinite(v)) return absl::InvalidArgumentError(absl::StrCat(name, ": values must be finite"));
  }
  return values;
}

absl::StatusOr<std::vector<double>> SizedValues(const cv::Mat& m, size_t count,
                                                const std::string& name) {
  absl::StatusOr<std::vector<double>> values = Values(m, name);
  if (!values.ok()) return values.status();
  if (values->size() != count) {
    return absl::InvalidArgumentError(
        absl::StrCat(name, ": expected ", count, " values, got ", values->size()));
  }
  return values;
}

absl::Status FillIntrinsics(const cv::Mat& k, const cv::Mat& d, const std::string& k_name,
                            const std::string& d_name, v1::CameraIntrinsics* camera) {
  absl::StatusOr<std::vector<double>> kv = SizedValues(k, 9, k_name);
  if (!kv.ok()) return kv.status();
  absl::StatusOr<std::vector<double>> dv = Values(d, d_name);
  if (!dv.ok()) return dv.status();
  if (!IsDistortionLength(static_cast<int>(dv->size()))) {
    return absl::InvalidArgumentError(absl::StrCat(
        d_name, ": expected 0, 4, 5 or 8 coefficients, got ", dv->size()));
  }
  const double fx = (*kv)[0], fy = (*kv)[4];
  if (!(fx > 0)) return absl::InvalidArgumentError(absl::StrCat(k_name, ".fx: must be > 0, got ", fx));
  if (!(fy > 0)) return absl::InvalidArgumentError(absl::StrCat(k_name, ".fy: must be > 0, got ", fy));
  camera->set_fx(fx);
  camera->set_fy(fy);
  camera->set_cx((*kv)[2]);
  camera->set_cy((*kv)[5]);
  for (double v : *dv) camera->add_distortion(v);
  return absl::OkStatus();
}

// A rectified pair: both cameras share fx, fy and cy; cx_right - cx_left is
// Middlebury's doffs; the right camera sits `baseline` along +x.
absl::StatusOr<v1::StereoCalibration> RectifiedPair(double fx, double fy, double cx_left,
                                                    double cx_right, double cy,
                                                    double baseline) {
  const cv::Mat k1 = (cv::Mat_<double>(3, 3) << fx, 0, cx_left, 0, fy, cy, 0, 0, 1);
  const cv::Mat k2 = (cv::Mat_<double>(3, 3) << fx, 0, cx_right, 0, fy, cy, 0, 0, 1);
  const cv::Mat t = (cv::Mat_<double>(3, 1) << -baseline, 0, 0);
  return CalibrationFromOpenCv(k1, cv::Mat(), k2, cv::Mat(), cv::Mat::eye(3, 3, CV_64F), t, true);
}

absl::StatusOr<std::vector<double>> ParseNumbers(absl::string_view text, size_t count,
                                                 const std::string& name) {
  std::vector<double> values;
  for (absl::string_view token : absl::StrSplit(text, absl::ByAnyChar(" \t;[],"), absl::SkipEmpty())) {
    double v = 0;
    if (!absl::SimpleAtod(token, &v) || !std::isfinite(v)) {
      return absl::InvalidArgumentError(absl::StrCat(name, ": '", token, "' is not a finite number"));
    }
    values.push_back(v);
  }
  if (values.size() != count) {
    return absl::InvalidArgumentError(
        absl::StrCat(name, ": expected ", count, " values, got ", values.size()));
  }
  return values;
}

// "key<separator>value" lines; later duplicates win.
std::map<std::string, std::string> Entries(const std::string& text, char separator) {
  std::map<std::string, std::string> entries;
  for (absl::string_view line : absl::StrSplit(text, '\n')) {
    const size_t at = line.find(separator);
    if (at == absl::string_view::npos) continue;
    entries[std::string(absl::StripAsciiWhitespace(line.substr(0, at)))] =
        std::string(absl::StripAsciiWhitespace(line.substr(at + 1)));
  }
  return entries;
}

absl::StatusOr<std::vector<double>> Entry(const std::map<std::string, std::string>& entries,
                                          const std::string& key, size_t count) {
  const auto it = entries.find(key);
  if (it == entries.end()) return absl::InvalidArgumentError(absl::StrCat("no ", key, " entry"));
  return ParseNumbers(it->second, count, key);
}

absl::StatusOr<CalibrationFile> ParseMiddlebury(const std::string& text) {
  const std::map<std::string, std::string> entries = Entries(text, '=');
  absl::StatusOr<std::vector<double>> cam0 = Entry(entries, "cam0", 9);
  if (!cam0.ok()) return cam0.status();
  absl::StatusOr<std::vector<double>> cam1 = Entry(entries, "cam1", 9);
  if (!cam1.ok()) return cam1.status();
  absl::StatusOr<std::vector<double>> baseline_mm = Entry(entries, "baseline", 1);
  if (!baseline_mm.ok()) return baseline_mm.status();
  const double fx = (*cam0)[0], fy = (*cam0)[4], cx0 = (*cam0)[2], cy = (*cam0)[5];
  const double cx1 = (*cam1)[2];
  // Rectified: one focal length and one cy for both views.
  for (const auto& [index, name] : {std::pair{0, "fx"}, std::pair{4, "fy"}, std::pair{5, "cy"}}) {
    if (std::abs((*cam1)[index] - (*cam0)[index]) > 1e-6 * std::abs((*cam0)[index]) + 1e-9) {
      return absl::InvalidArgumentError(absl::StrCat(
          "cam1.", name, ": ", (*cam1)[index], " differs from cam0's ", (*cam0)[index],
          " (not a rectified pair)"));
    }
  }
  if (entries.count("doffs")) {
    absl::StatusOr<std::vector<double>> doffs = Entry(entries, "doffs", 1);
    if (!doffs.ok()) return doffs.status();
    if (std::abs((*doffs)[0] - (cx1 - cx0)) > 1e-2) {
      return absl::InvalidArgumentError(absl::StrCat(
          "doffs: ", (*doffs)[0], " is not cam1's cx - cam0's cx = ", cx1 - cx0));
    }
  }
  CalibrationFile file;
  absl::StatusOr<v1::StereoCalibration> calibration =
      RectifiedPair(fx, fy, cx0, cx1, cy, (*baseline_mm)[0] / 1000.0);
  if (!calibration.ok()) return calibration.status();
  file.calibration = *std::move(calibration);
  file.length_unit = kMetres;
  if (entries.count("width") && entries.count("height")) {
    absl::StatusOr<std::vector<double>> w = Entry(entries, "width", 1);
    if (!w.ok()) return w.status();
    absl::StatusOr<std::vector<double>> h = Entry(entries, "height", 1);
    if (!h.ok()) return h.status();
    file.image_size = cv::Size(static_cast<int>((*w)[0]), static_cast<int>((*h)[0]));
  }
  if (entries.count("ndisp")) {
    absl::StatusOr<std::vector<double>> ndisp = Entry(entries, "ndisp", 1);
    if (!ndisp.ok()) return ndisp.status();
    file.disparity_levels = static_cast<int>((*ndisp)[0]);
  }
  return file;
}

absl::StatusOr<CalibrationFile> ParseKitti(const std::string& text) {
  const std::map<std::string, std::string> entries = Entries(text, ':');
  // P_rect_0i = K [I | t_i]: t_i x fx is the i-th camera's x offset, negated.
  absl::StatusOr<std::vector<double>> left = Entry(entries, "P_rect_02", 12);
  if (!left.ok()) return left.status();
  absl::StatusOr<std::vector<double>> right = Entry(entries, "P_rect_03", 12);
  if (!right.ok()) return right.status();
  const double fx = (*left)[0];
  if (!(fx > 0)) return absl::InvalidArgumentError(absl::StrCat("P_rect_02.fx: must be > 0, got ", fx));
  const double baseline = ((*left)[3] - (*right)[3]) / fx;
  if (!(baseline > 0)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "P_rect_03: the right camera must sit right of the left one (baseline ", baseline, ")"));
  }
  CalibrationFile file;
  absl::StatusOr<v1::StereoCalibration> calibration =
      RectifiedPair(fx, (*left)[5], (*left)[2], (*right)[2], (*left)[6], baseline);
  if (!calibration.ok()) return calibration.status();
  file.calibration = *std::move(calibration);
  file.length_unit = kMetres;
  if (entries.count("S_rect_02")) {
    absl::StatusOr<std::vector<double>> size = Entry(entries, "S_rect_02", 2);
    if (!size.ok()) return size.status();
    file.image_size = cv::Size(static_cast<int>((*size)[0]), static_cast<int>((*size)[1]));
  }
  return file;
}

absl::StatusOr<cv::Mat> Matrix(const cv::FileStorage& storage, const std::vector<std::string>& names) {
  for (const std::string& name : names) {
    const cv::FileNode node = storage[name];
    if (node.empty() || node.isNone()) continue;
    cv::Mat m;
    try {
      node >> m;
    } catch (const cv::Exception&) {
      return absl::InvalidArgumentError(absl::StrCat(name, ": not an OpenCV matrix"));
    }
    if (m.empty() && name[0] != 'D') {
      return absl::InvalidArgumentError(absl::StrCat(name, ": not an OpenCV matrix"));
    }
    return m;
  }
  return absl::InvalidArgumentError(absl::StrCat("no ", absl::StrJoin(names, " or "), " matrix"));
}

absl::StatusOr<CalibrationFile> ParseOpenCv(const std::string& text) {
  cv::FileStorage storage;
  try {
    storage.open(text, cv::FileStorage::READ | cv::FileStorage::MEMORY);
  } catch (const cv::Exception& e) {
    return absl::InvalidArgumentError(absl::StrCat("not readable by cv::FileStorage: ", e.msg));
  }
  if (!storage.isOpened()) return absl::InvalidArgumentError("not readable by cv::FileStorage");
  cv::Mat m[6];
  const std::vector<std::string> names[6] = {{"K1", "M1"}, {"D1"}, {"K2", "M2"}, {"D2"}, {"R"}, {"T"}};
  for (int i = 0; i < 6; ++i) {
    absl::StatusOr<cv::Mat> matrix = Matrix(storage, names[i]);
    if (!matrix.ok()) return matrix.status();
    m[i] = *std::move(matrix);
    // Report a camera's bad matrix before a later missing one, in file order.
    if (i == 1 || i == 3) {
      v1::CameraIntrinsics camera;
      const std::string index = i == 1 ? "1" : "2";
      if (absl::Status s = FillIntrinsics(m[i - 1], m[i], "K" + index, "D" + index, &camera);
          !s.ok()) {
        return s;
      }
    }
  }
  CalibrationFile file;
  absl::StatusOr<v1::StereoCalibration> calibration =
      CalibrationFromOpenCv(m[0], m[1], m[2], m[3], m[4], m[5]);
  if (!calibration.ok()) return calibration.status();
  file.calibration = *std::move(calibration);
  const cv::FileNode unit = storage["length_unit"];
  if (unit.isString()) file.length_unit = static_cast<std::string>(unit);
  const cv::FileNode width = storage["image_width"], height = storage["image_height"];
  if (width.isInt() && height.isInt()) {
    file.image_size = cv::Size(static_cast<int>(width), static_cast<int>(height));
  }
  const cv::FileNode rms = storage["rms"];
  if (rms.isReal()) file.rms_reprojection_error_px = static_cast<double>(rms);
  return file;
}

bool HasLine(const std::string& text, const char* pattern) {
  return std::regex_search(text, std::regex(pattern, std::regex::multiline));
}

}  // namespace

absl::StatusOr<v1::StereoCalibration> CalibrationFromOpenCv(const cv::Mat& k1, const cv::Mat& d1,
                                                            const cv::Mat& k2, const cv::Mat& d2,
                                                            const cv::Mat& r, const cv::Mat& t,
                                                            bool rectified) {
  v1::StereoCalibration calibration;
  if (absl::Status s = FillIntrinsics(k1, d1, "K1", "D1", calibration.mutable_left()); !s.ok()) return s;
  if (absl::Status s = FillIntrinsics(k2, d2, "K2", "D2", calibration.mutable_right()); !s.ok()) return s;
  absl::StatusOr<std::vector<double>> rv = SizedValues(r, 9, "R");
  if (!rv.ok()) return rv.status();
  absl::StatusOr<std::vector<double>> tv = SizedValues(t, 3, "T");
  if (!tv.ok()) return tv.status();
  for (double v : *rv) calibration.add_rotation(v);
  for (double v : *tv) calibration.add_translation(v);
  calibration.set_rectified(rectified);
  return calibration;
}

CalibrationMatrices ToOpenCv(const v1::StereoCalibration& c) {
  const auto k = [](const v1::CameraIntrinsics& i) {
    return cv::Mat((cv::Mat_<double>(3, 3) << i.fx(), 0, i.cx(), 0, i.fy(), i.cy(), 0, 0, 1));
  };
  const auto d = [](const v1::CameraIntrinsics& i) {
    if (i.distortion().empty()) return cv::Mat();
    return cv::Mat(std::vector<double>(i.distortion().begin(), i.distortion().end()), true)
        .reshape(1, 1);
  };
  CalibrationMatrices m;
  m.k1 = k(c.left());
  m.d1 = d(c.left());
  m.k2 = k(c.right());
  m.d2 = d(c.right());
  m.r = cv::Mat(std::vector<double>(c.rotation().begin(), c.rotation().end()), true).reshape(1, 3);
  m.t = cv::Mat(std::vector<double>(c.translation().begin(), c.translation().end()), true);
  return m;
}

absl::StatusOr<CalibrationFile> ReadCalibrationFile(const std::string& path) {
  absl::StatusOr<std::string> text = ReadFileBytes(path);
  if (!text.ok()) return text.status();
  const absl::string_view start = absl::StripLeadingAsciiWhitespace(*text);
  absl::StatusOr<CalibrationFile> file;
  if (absl::StartsWith(start, "<?xml") || absl::StartsWith(start, "<opencv_storage") ||
      absl::StartsWith(start, "%YAML") || absl::StrContains(*text, "!!opencv-matrix")) {
    file = ParseOpenCv(*text);
  } else if (HasLine(*text, R"(^\s*cam0\s*=)")) {
    file = ParseMiddlebury(*text);
  } else if (HasLine(*text, R"(^\s*P_rect_02\s*:)")) {
    file = ParseKitti(*text);
  } else {
    return absl::InvalidArgumentError(absl::StrCat(
        "calibration ", path, ": neither OpenCV YAML/XML with K1 D1 K2 D2 R T, Middlebury "
        "calib.txt (cam0=...) nor KITTI calib_cam_to_cam.txt (P_rect_02: ...)"));
  }
  if (!file.ok()) {
    return absl::Status(file.status().code(),
                        absl::StrCat("calibration ", path, ": ", file.status().message()));
  }
  return file;
}

absl::Status WriteCalibrationYaml(const std::string& path, const CalibrationFile& file) {
  const CalibrationMatrices m = ToOpenCv(file.calibration);
  try {
    cv::FileStorage storage(path, cv::FileStorage::WRITE | cv::FileStorage::FORMAT_YAML);
    if (!storage.isOpened()) return absl::InternalError(absl::StrCat("cannot write ", path));
    if (file.image_size) {
      storage << "image_width" << file.image_size->width;
      storage << "image_height" << file.image_size->height;
    }
    if (!file.length_unit.empty()) storage << "length_unit" << file.length_unit;
    if (file.rms_reprojection_error_px) storage << "rms" << *file.rms_reprojection_error_px;
    storage << "K1" << m.k1 << "D1" << m.d1 << "K2" << m.k2 << "D2" << m.d2 << "R" << m.r
            << "T" << m.t;
  } catch (const cv::Exception& e) {
    return absl::InternalError(absl::StrCat("cannot write ", path, ": ", e.msg));
  }
  return absl::OkStatus();
}

}  // namespace depth::client
