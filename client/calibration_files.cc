#include "client/calibration_files.h"

#include <algorithm>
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

// The coefficient counts each distortion model takes, and its name in files
// (ROS camera_info's, also written to and read from OpenCV YAML).
struct DistortionModelInfo {
  v1::DistortionModel model;
  const char* file_name;
  std::vector<int> counts;
  const char* coefficients;
};
const std::vector<DistortionModelInfo>& DistortionModels() {
  static const auto* models = new std::vector<DistortionModelInfo>{
      {v1::DISTORTION_MODEL_UNSPECIFIED, "", {0, 4, 5, 8}, "k1 k2 p1 p2 [k3 [k4 k5 k6]]"},
      {v1::DISTORTION_MODEL_PLUMB_BOB, "plumb_bob", {0, 4, 5}, "k1 k2 p1 p2 [k3]"},
      {v1::DISTORTION_MODEL_RATIONAL_POLYNOMIAL, "rational_polynomial", {0, 8},
       "k1 k2 p1 p2 k3 k4 k5 k6"},
      {v1::DISTORTION_MODEL_EQUIDISTANT, "equidistant", {4}, "k1 k2 k3 k4"},
  };
  return *models;
}

const DistortionModelInfo& InfoOf(v1::DistortionModel model) {
  for (const DistortionModelInfo& info : DistortionModels()) {
    if (info.model == model) return info;
  }
  return DistortionModels().front();
}

// "0, 4, 5 or 8".
std::string Alternatives(const std::vector<int>& counts) {
  const std::vector<int> head(counts.begin(), counts.end() - 1);
  return head.empty() ? absl::StrCat(counts.back())
                      : absl::StrCat(absl::StrJoin(head, ", "), " or ", counts.back());
}

absl::StatusOr<v1::DistortionModel> DistortionModelNamed(const std::string& name,
                                                         const std::string& field) {
  for (const DistortionModelInfo& info : DistortionModels()) {
    if (*info.file_name && name == info.file_name) return info.model;
  }
  return absl::InvalidArgumentError(absl::StrCat(
      field, ": unknown distortion model '", name,
      "'; known: plumb_bob, rational_polynomial, equidistant"));
}

absl::StatusOr<std::vector<double>> Values(const cv::Mat& m, const std::string& name) {
  if (m.empty()) return std::vector<double>();
  if (m.channels() != 1) return absl::InvalidArgumentError(absl::StrCat(name, ": not a matrix"));
  // reshape needs one continuous block; a colRange or ROI is copied first.
  const cv::Mat continuous = m.isContinuous() ? m : m.clone();
  cv::Mat doubles;
  continuous.reshape(1, 1).convertTo(doubles, CV_64F);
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

absl::Status FillIntrinsics(const cv::Mat& k, const cv::Mat& d, v1::DistortionModel model,
                            const std::string& k_name, const std::string& d_name,
                            v1::CameraIntrinsics* camera) {
  absl::StatusOr<std::vector<double>> kv = SizedValues(k, 9, k_name);
  if (!kv.ok()) return kv.status();
  absl::StatusOr<std::vector<double>> dv = Values(d, d_name);
  if (!dv.ok()) return dv.status();
  const DistortionModelInfo& info = InfoOf(model);
  if (std::find(info.counts.begin(), info.counts.end(), static_cast<int>(dv->size())) ==
      info.counts.end()) {
    return absl::InvalidArgumentError(absl::StrCat(
        d_name, ": expected ", Alternatives(info.counts), " coefficients (",
        info.coefficients, *info.file_name ? absl::StrCat(", ", info.file_name) : "", "), got ",
        dv->size()));
  }
  const double fx = (*kv)[0], fy = (*kv)[4];
  if (!(fx > 0)) return absl::InvalidArgumentError(absl::StrCat(k_name, ".fx: must be > 0, got ", fx));
  if (!(fy > 0)) return absl::InvalidArgumentError(absl::StrCat(k_name, ".fy: must be > 0, got ", fy));
  camera->set_fx(fx);
  camera->set_fy(fy);
  camera->set_cx((*kv)[2]);
  camera->set_cy((*kv)[5]);
  for (double v : *dv) camera->add_distortion(v);
  camera->set_distortion_model(model);
  return absl::OkStatus();
}

// A rectified pair: both cameras share fx, fy and cy; cx_right - cx_left is
// Middlebury's doffs; the right camera sits `baseline` along +x.
absl::StatusOr<v1::StereoCalibration> RectifiedPair(double fx, double fy, double cx_left,
                                                    double cx_right, double cy, double baseline,
                                                    cv::Size image_size) {
  const cv::Mat k1 = (cv::Mat_<double>(3, 3) << fx, 0, cx_left, 0, fy, cy, 0, 0, 1);
  const cv::Mat k2 = (cv::Mat_<double>(3, 3) << fx, 0, cx_right, 0, fy, cy, 0, 0, 1);
  const cv::Mat t = (cv::Mat_<double>(3, 1) << -baseline, 0, 0);
  OpenCvCameraModel model;
  model.rectified = true;
  model.image_size = image_size;
  return CalibrationFromOpenCv(k1, cv::Mat(), k2, cv::Mat(), cv::Mat::eye(3, 3, CV_64F), t, model);
}

// A "width x height" pair of positive whole numbers.
absl::StatusOr<cv::Size> ImageSize(double width, double height, const std::string& name) {
  if (!(width >= 1 && height >= 1 && width == std::floor(width) && height == std::floor(height) &&
        width <= 1 << 20 && height <= 1 << 20)) {
    return absl::InvalidArgumentError(absl::StrCat(
        name, ": ", width, " x ", height, " is not an image size (positive whole pixels)"));
  }
  return cv::Size(static_cast<int>(width), static_cast<int>(height));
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
  if (!((*baseline_mm)[0] > 0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("baseline: must be > 0 (millimetres), got ", (*baseline_mm)[0]));
  }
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
  cv::Size size;
  if (entries.count("width") || entries.count("height")) {
    absl::StatusOr<std::vector<double>> w = Entry(entries, "width", 1);
    if (!w.ok()) return w.status();
    absl::StatusOr<std::vector<double>> h = Entry(entries, "height", 1);
    if (!h.ok()) return h.status();
    absl::StatusOr<cv::Size> parsed = ImageSize((*w)[0], (*h)[0], "width, height");
    if (!parsed.ok()) return parsed.status();
    size = *parsed;
  }
  CalibrationFile file;
  absl::StatusOr<v1::StereoCalibration> calibration =
      RectifiedPair(fx, fy, cx0, cx1, cy, (*baseline_mm)[0] / 1000.0, size);
  if (!calibration.ok()) return calibration.status();
  file.calibration = *std::move(calibration);
  file.length_unit = kMetres;
  if (entries.count("ndisp")) {
    absl::StatusOr<std::vector<double>> ndisp = Entry(entries, "ndisp", 1);
    if (!ndisp.ok()) return ndisp.status();
    if (!((*ndisp)[0] >= 1 && (*ndisp)[0] == std::floor((*ndisp)[0]))) {
      return absl::InvalidArgumentError(
          absl::StrCat("ndisp: ", (*ndisp)[0], " is not a positive whole number of pixels"));
    }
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
  cv::Size size;
  if (entries.count("S_rect_02")) {
    absl::StatusOr<std::vector<double>> s = Entry(entries, "S_rect_02", 2);
    if (!s.ok()) return s.status();
    absl::StatusOr<cv::Size> parsed = ImageSize((*s)[0], (*s)[1], "S_rect_02");
    if (!parsed.ok()) return parsed.status();
    size = *parsed;
  }
  CalibrationFile file;
  absl::StatusOr<v1::StereoCalibration> calibration =
      RectifiedPair(fx, (*left)[5], (*left)[2], (*right)[2], (*left)[6], baseline, size);
  if (!calibration.ok()) return calibration.status();
  file.calibration = *std::move(calibration);
  file.length_unit = kMetres;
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
  OpenCvCameraModel model;
  const cv::FileNode model_node = storage["distortion_model"];
  const bool model_given = !model_node.empty() && !model_node.isNone();
  if (model_given) {
    if (!model_node.isString()) return absl::InvalidArgumentError("distortion_model: not a name");
    absl::StatusOr<v1::DistortionModel> named =
        DistortionModelNamed(static_cast<std::string>(model_node), "distortion_model");
    if (!named.ok()) return named.status();
    model.distortion_model = *named;
  }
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
      if (absl::Status s = FillIntrinsics(m[i - 1], m[i], model.distortion_model, "K" + index,
                                          "D" + index, &camera);
          !s.ok()) {
        return s;
      }
      // cv::fisheye writes k1..k4, OpenCV's other calibrations 5 or more.
      if (!model_given && camera.distortion_size() == 4) {
        return absl::InvalidArgumentError(absl::StrCat(
            "D", index, ": 4 coefficients are ambiguous (cv::fisheye's k1 k2 k3 k4, or k1 k2 p1 "
            "p2); say which with distortion_model: equidistant or plumb_bob"));
      }
    }
  }
  const cv::FileNode width = storage["image_width"], height = storage["image_height"];
  const cv::FileNode image_size = storage["imageSize"];
  if (!width.empty() || !height.empty()) {
    if (!width.isInt() || !height.isInt()) {
      return absl::InvalidArgumentError("image_width, image_height: give both, as whole numbers");
    }
    absl::StatusOr<cv::Size> size = ImageSize(static_cast<int>(width), static_cast<int>(height),
                                              "image_width, image_height");
    if (!size.ok()) return size.status();
    model.image_size = *size;
  } else if (!image_size.empty()) {
    if (!image_size.isSeq() || image_size.size() != 2 || !image_size[0].isInt() ||
        !image_size[1].isInt()) {
      return absl::InvalidArgumentError("imageSize: expected [ width, height ]");
    }
    absl::StatusOr<cv::Size> size =
        ImageSize(static_cast<int>(image_size[0]), static_cast<int>(image_size[1]), "imageSize");
    if (!size.ok()) return size.status();
    model.image_size = *size;
  }
  CalibrationFile file;
  absl::StatusOr<v1::StereoCalibration> calibration =
      CalibrationFromOpenCv(m[0], m[1], m[2], m[3], m[4], m[5], model);
  if (!calibration.ok()) return calibration.status();
  file.calibration = *std::move(calibration);
  const cv::FileNode unit = storage["length_unit"];
  if (unit.isString()) file.length_unit = static_cast<std::string>(unit);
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
                                                            const OpenCvCameraModel& model) {
  v1::StereoCalibration calibration;
  if (absl::Status s = FillIntrinsics(k1, d1, model.distortion_model, "K1", "D1",
                                      calibration.mutable_left());
      !s.ok()) {
    return s;
  }
  if (absl::Status s = FillIntrinsics(k2, d2, model.distortion_model, "K2", "D2",
                                      calibration.mutable_right());
      !s.ok()) {
    return s;
  }
  if (model.image_size.width < 0 || model.image_size.height < 0 ||
      (model.image_size.width == 0) != (model.image_size.height == 0)) {
    return absl::InvalidArgumentError(absl::StrCat("image_size: ", model.image_size.width, "x",
                                                   model.image_size.height,
                                                   "; give both or neither"));
  }
  absl::StatusOr<std::vector<double>> rv = SizedValues(r, 9, "R");
  if (!rv.ok()) return rv.status();
  absl::StatusOr<std::vector<double>> tv = SizedValues(t, 3, "T");
  if (!tv.ok()) return tv.status();
  for (double v : *rv) calibration.add_rotation(v);
  for (double v : *tv) calibration.add_translation(v);
  calibration.set_rectified(model.rectified);
  calibration.set_image_width(static_cast<uint32_t>(model.image_size.width));
  calibration.set_image_height(static_cast<uint32_t>(model.image_size.height));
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
    const v1::StereoCalibration& c = file.calibration;
    if (c.image_width() > 0) {
      storage << "image_width" << static_cast<int>(c.image_width());
      storage << "image_height" << static_cast<int>(c.image_height());
    }
    if (c.left().distortion_model() != v1::DISTORTION_MODEL_UNSPECIFIED) {
      storage << "distortion_model" << InfoOf(c.left().distortion_model()).file_name;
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
