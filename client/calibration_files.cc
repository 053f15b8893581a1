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

// A line of `text` starting with `prefix` (after indentation).
bool HasLineStart(const std::string& text, absl::string_view prefix) {
  for (absl::string_view line : absl::StrSplit(text, '\n')) {
    if (absl::StartsWith(absl::StripLeadingAsciiWhitespace(line), prefix)) return true;
  }
  return false;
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

// KITTI raw: cameras 02 and 03 before rectification, x_i = R_0i x_0 + T_0i.
absl::StatusOr<std::optional<v1::StereoCalibration>> KittiRaw(
    const std::map<std::string, std::string>& entries) {
  const char* keys[] = {"K_02", "D_02", "R_02", "T_02", "S_02", "K_03", "D_03", "R_03", "T_03", "S_03"};
  const size_t counts[] = {9, 5, 9, 3, 2, 9, 5, 9, 3, 2};
  int present = 0;
  for (const char* key : keys) present += entries.count(key) ? 1 : 0;
  if (present == 0) return std::nullopt;
  std::vector<double> v[10];
  for (int i = 0; i < 10; ++i) {
    if (!entries.count(keys[i])) {
      return absl::InvalidArgumentError(absl::StrCat(
          "no ", keys[i], " entry (the raw cameras need K, D, R, T and S of 02 and 03)"));
    }
    absl::StatusOr<std::vector<double>> values = Entry(entries, keys[i], counts[i]);
    if (!values.ok()) return values.status();
    v[i] = *std::move(values);
  }
  absl::StatusOr<cv::Size> size = ImageSize(v[4][0], v[4][1], "S_02");
  if (!size.ok()) return size.status();
  if (v[9] != v[4]) return absl::InvalidArgumentError("S_03: differs from S_02");
  const cv::Mat r02 = cv::Mat(v[2], true).reshape(1, 3), r03 = cv::Mat(v[7], true).reshape(1, 3);
  const cv::Mat t02 = cv::Mat(v[3], true), t03 = cv::Mat(v[8], true);
  const cv::Mat r = r03 * r02.t();
  const cv::Mat t = t03 - r * t02;
  OpenCvCameraModel model;
  model.image_size = *size;
  absl::StatusOr<v1::StereoCalibration> raw = CalibrationFromOpenCv(
      cv::Mat(v[0], true), cv::Mat(v[1], true), cv::Mat(v[5], true), cv::Mat(v[6], true), r, t,
      model);
  if (!raw.ok()) {
    // Name KITTI's entries rather than OpenCV's.
    std::string message(raw.status().message());
    for (auto [from, to] : {std::pair{"K1", "K_02"}, std::pair{"D1", "D_02"},
                            std::pair{"K2", "K_03"}, std::pair{"D2", "D_03"}}) {
      if (absl::StartsWith(message, from)) message = to + message.substr(2);
    }
    return absl::InvalidArgumentError(message);
  }
  return std::optional<v1::StereoCalibration>(*std::move(raw));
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
  absl::StatusOr<std::optional<v1::StereoCalibration>> raw = KittiRaw(entries);
  if (!raw.ok()) return raw.status();
  file.unrectified = *std::move(raw);
  return file;
}

// One calibration's FileStorage documents (OpenCV's sample splits it into
// intrinsics.yml and extrinsics.yml); an entry is taken from the first that
// has it.
using Storages = std::vector<const cv::FileStorage*>;

cv::FileNode Node(const Storages& storages, const std::string& name) {
  for (const cv::FileStorage* storage : storages) {
    cv::FileNode node = (*storage)[name];
    if (!node.empty() && !node.isNone()) return node;
  }
  return cv::FileNode();
}

absl::StatusOr<cv::Mat> Matrix(const Storages& storages, const std::vector<std::string>& names) {
  for (const std::string& name : names) {
    const cv::FileNode node = Node(storages, name);
    if (node.empty()) continue;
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

absl::Status OpenStorage(const std::string& text, cv::FileStorage* storage) {
  try {
    storage->open(text, cv::FileStorage::READ | cv::FileStorage::MEMORY);
  } catch (const cv::Exception& e) {
    return absl::InvalidArgumentError(absl::StrCat("not readable by cv::FileStorage: ", e.msg));
  }
  if (!storage->isOpened()) return absl::InvalidArgumentError("not readable by cv::FileStorage");
  return absl::OkStatus();
}

absl::StatusOr<CalibrationFile> ParseOpenCv(const Storages& storage) {
  OpenCvCameraModel model;
  const cv::FileNode model_node = Node(storage, "distortion_model");
  const bool model_given = !model_node.empty();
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
  const cv::FileNode width = Node(storage, "image_width"), height = Node(storage, "image_height");
  const cv::FileNode image_size = Node(storage, "imageSize");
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
  const cv::FileNode unit = Node(storage, "length_unit");
  if (unit.isString()) file.length_unit = static_cast<std::string>(unit);
  const cv::FileNode rms = Node(storage, "rms");
  if (rms.isReal()) file.rms_reprojection_error_px = static_cast<double>(rms);
  return file;
}

// One camera of a ROS camera_info YAML (camera_calibration's and the camera
// drivers' format).
struct RosCamera {
  cv::Mat k, d, r, p;
  v1::DistortionModel model = v1::DISTORTION_MODEL_UNSPECIFIED;
  cv::Size size;
};

bool IsRosCameraInfo(const std::string& text) {
  return HasLineStart(text, "camera_matrix:") && HasLineStart(text, "projection_matrix:");
}

// NAME: {rows: R, cols: C, data: [...]}.
absl::StatusOr<cv::Mat> RosMatrix(const cv::FileStorage& storage, const std::string& name,
                                  int rows, int cols) {
  const cv::FileNode node = storage[name];
  if (node.empty() || node.isNone()) return absl::InvalidArgumentError(absl::StrCat("no ", name));
  const cv::FileNode data = node["data"];
  if (!node.isMap() || !data.isSeq()) {
    return absl::InvalidArgumentError(absl::StrCat(name, ": expected rows, cols and data: [...]"));
  }
  const int n = static_cast<int>(data.size());
  const cv::FileNode r = node["rows"], c = node["cols"];
  if (!r.isInt() || !c.isInt() || static_cast<int>(r) * static_cast<int>(c) != n ||
      (rows > 0 && (static_cast<int>(r) != rows || static_cast<int>(c) != cols))) {
    return absl::InvalidArgumentError(absl::StrCat(
        name, ": expected ", rows > 0 ? absl::StrCat(rows, "x", cols) : "rows x cols",
        " values, got rows ", r.isInt() ? absl::StrCat(static_cast<int>(r)) : "?", ", cols ",
        c.isInt() ? absl::StrCat(static_cast<int>(c)) : "?", " and ", n, " values"));
  }
  cv::Mat m(1, n, CV_64F);
  for (int i = 0; i < n; ++i) {
    if (!data[i].isReal() && !data[i].isInt()) {
      return absl::InvalidArgumentError(absl::StrCat(name, ": data[", i, "] is not a number"));
    }
    m.at<double>(i) = static_cast<double>(data[i]);
    if (!std::isfinite(m.at<double>(i))) {
      return absl::InvalidArgumentError(absl::StrCat(name, ": values must be finite"));
    }
  }
  return rows > 0 ? m.reshape(1, rows) : m;
}

absl::StatusOr<RosCamera> ParseRosCamera(const std::string& text) {
  // cv::FileStorage reads ROS's YAML once it carries OpenCV's header.
  std::string body = text;
  if (absl::StartsWith(absl::StripLeadingAsciiWhitespace(body), "%YAML")) {
    body = body.substr(body.find('\n') + 1);
  }
  cv::FileStorage storage;
  if (absl::Status s = OpenStorage("%YAML:1.0\n---\n" + body, &storage); !s.ok()) return s;
  RosCamera camera;
  const cv::FileNode width = storage["image_width"], height = storage["image_height"];
  if (!width.isInt() || !height.isInt()) {
    return absl::InvalidArgumentError("image_width, image_height: give both, as whole numbers");
  }
  absl::StatusOr<cv::Size> size = ImageSize(static_cast<int>(width), static_cast<int>(height),
                                            "image_width, image_height");
  if (!size.ok()) return size.status();
  camera.size = *size;
  const cv::FileNode model = storage["distortion_model"];
  if (!model.isString()) return absl::InvalidArgumentError("no distortion_model");
  absl::StatusOr<v1::DistortionModel> named =
      DistortionModelNamed(static_cast<std::string>(model), "distortion_model");
  if (!named.ok()) return named.status();
  camera.model = *named;
  absl::StatusOr<cv::Mat> k = RosMatrix(storage, "camera_matrix", 3, 3);
  if (!k.ok()) return k.status();
  absl::StatusOr<cv::Mat> d = RosMatrix(storage, "distortion_coefficients", 0, 0);
  if (!d.ok()) return d.status();
  absl::StatusOr<cv::Mat> r = RosMatrix(storage, "rectification_matrix", 3, 3);
  if (!r.ok()) return r.status();
  absl::StatusOr<cv::Mat> p = RosMatrix(storage, "projection_matrix", 3, 4);
  if (!p.ok()) return p.status();
  camera.k = *k;
  camera.d = *d;
  camera.r = *r;
  camera.p = *p;
  v1::CameraIntrinsics check;
  if (absl::Status s = FillIntrinsics(camera.k, camera.d, camera.model, "camera_matrix",
                                      "distortion_coefficients", &check);
      !s.ok()) {
    return s;
  }
  const cv::Matx33d rotation(camera.r);
  const cv::Matx33d error = rotation.t() * rotation - cv::Matx33d::eye();
  for (double e : error.val) {
    if (std::abs(e) > 1e-4) return absl::InvalidArgumentError("rectification_matrix: not a rotation");
  }
  if (!(camera.p.at<double>(0, 0) > 0)) {
    return absl::InvalidArgumentError("projection_matrix: fx' must be > 0");
  }
  return camera;
}

bool IsIdentity(const cv::Mat& m) { return cv::norm(m, cv::Mat::eye(3, 3, CV_64F), cv::NORM_INF) < 1e-9; }

// The stereo pair of two camera_info files: x_right = R x_left + T with
// R = R2^T R1 and T = R2^T (P2[0,3] / P2[0,0], 0, 0); identity R and zero D
// on both: an already rectified pair.
absl::StatusOr<CalibrationFile> RosPair(const RosCamera& left, const RosCamera& right) {
  if (right.size != left.size) {
    return absl::InvalidArgumentError(absl::StrCat(
        "right image_width, image_height: ", right.size.width, "x", right.size.height,
        " differs from the left camera's ", left.size.width, "x", left.size.height));
  }
  if (right.model != left.model) {
    return absl::InvalidArgumentError(absl::StrCat(
        "right distortion_model: ", InfoOf(right.model).file_name, " differs from the left's ",
        InfoOf(left.model).file_name, " (a pair shares one model)"));
  }
  const double left_tx = left.p.at<double>(0, 3);
  if (std::abs(left_tx) > 1e-9 * left.p.at<double>(0, 0)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "left projection_matrix: Tx = ", left_tx,
        " is not 0: give the left camera's file first, then the right's"));
  }
  const double tx = right.p.at<double>(0, 3) / right.p.at<double>(0, 0);
  if (!(tx < 0)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "right projection_matrix: Tx / fx' = ", tx,
        " must be < 0 (the right camera right of the left one; files swapped?)"));
  }
  const cv::Mat r = right.r.t() * left.r;
  const cv::Mat t = right.r.t() * (cv::Mat_<double>(3, 1) << tx, 0, 0);
  const bool rectified = IsIdentity(left.r) && IsIdentity(right.r) &&
                         cv::countNonZero(left.d) == 0 && cv::countNonZero(right.d) == 0;
  OpenCvCameraModel model;
  model.rectified = rectified;
  model.distortion_model = rectified ? v1::DISTORTION_MODEL_UNSPECIFIED : left.model;
  model.image_size = left.size;
  absl::StatusOr<v1::StereoCalibration> calibration =
      CalibrationFromOpenCv(left.k, rectified ? cv::Mat() : left.d, right.k,
                            rectified ? cv::Mat() : right.d, r, t, model);
  if (!calibration.ok()) return calibration.status();
  CalibrationFile file;
  file.calibration = *std::move(calibration);
  // REP 104: P's Tx = -fx' * baseline in metres.
  file.length_unit = kMetres;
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

const v1::StereoCalibration& CalibrationForImages(const CalibrationFile& file, cv::Size images) {
  const auto size_of = [](const v1::StereoCalibration& c) {
    return cv::Size(static_cast<int>(c.image_width()), static_cast<int>(c.image_height()));
  };
  if (file.unrectified && size_of(*file.unrectified) == images &&
      size_of(file.calibration) != images) {
    return *file.unrectified;
  }
  return file.calibration;
}

absl::StatusOr<CalibrationFile> ReadCalibrationFiles(const std::string& first,
                                                     const std::string& second) {
  absl::StatusOr<std::string> first_text = ReadFileBytes(first);
  if (!first_text.ok()) return first_text.status();
  absl::StatusOr<std::string> second_text = ReadFileBytes(second);
  if (!second_text.ok()) return second_text.status();
  const auto named = [](const std::string& path, const absl::Status& s) {
    return absl::Status(s.code(), absl::StrCat("calibration ", path, ": ", s.message()));
  };
  absl::StatusOr<CalibrationFile> file;
  if (IsRosCameraInfo(*first_text) || IsRosCameraInfo(*second_text)) {
    absl::StatusOr<RosCamera> left = ParseRosCamera(*first_text);
    if (!left.ok()) return named(first, left.status());
    absl::StatusOr<RosCamera> right = ParseRosCamera(*second_text);
    if (!right.ok()) return named(second, right.status());
    file = RosPair(*left, *right);
  } else {
    cv::FileStorage intrinsics, extrinsics;
    if (absl::Status s = OpenStorage(*first_text, &intrinsics); !s.ok()) return named(first, s);
    if (absl::Status s = OpenStorage(*second_text, &extrinsics); !s.ok()) return named(second, s);
    // OpenCV's stereo_calib sample: M1 D1 M2 D2 in the first, R T in the second.
    for (const char* name : {"R", "T"}) {
      const cv::FileNode node = extrinsics[name];
      if (node.empty() || node.isNone()) {
        return named(second, absl::InvalidArgumentError(absl::StrCat(
                                 "no ", name, " matrix (the second file holds the extrinsics)")));
      }
    }
    file = ParseOpenCv({&intrinsics, &extrinsics});
  }
  if (!file.ok()) return named(absl::StrCat(first, ",", second), file.status());
  return file;
}

absl::StatusOr<CalibrationFile> ReadCalibrationFlag(const std::string& value) {
  const std::vector<std::string> paths = absl::StrSplit(value, ',');
  if (paths.size() == 1) return ReadCalibrationFile(paths[0]);
  if (paths.size() == 2) return ReadCalibrationFiles(paths[0], paths[1]);
  return absl::InvalidArgumentError(
      absl::StrCat("calibration ", value, ": give one file or two separated by a comma"));
}

absl::StatusOr<CalibrationFile> ReadCalibrationFile(const std::string& path) {
  absl::StatusOr<std::string> text = ReadFileBytes(path);
  if (!text.ok()) return text.status();
  const absl::string_view start = absl::StripLeadingAsciiWhitespace(*text);
  absl::StatusOr<CalibrationFile> file;
  if (absl::StartsWith(start, "<?xml") || absl::StartsWith(start, "<opencv_storage") ||
      absl::StartsWith(start, "%YAML") || absl::StrContains(*text, "!!opencv-matrix")) {
    cv::FileStorage storage;
    if (absl::Status s = OpenStorage(*text, &storage); !s.ok()) {
      file = s;
    } else {
      file = ParseOpenCv({&storage});
    }
  } else if (IsRosCameraInfo(*text)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "calibration ", path, ": a ROS camera_info holds one camera; give the left and the right "
        "file (left.yaml,right.yaml)"));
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
