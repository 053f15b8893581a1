"""Stereo calibrations: from OpenCV matrices or the files `depthctl --calib` reads.

Calibration.read() tells the formats apart by content, with the checks and
the messages of the C++ reader (client/calibration_files.h):
- OpenCV FileStorage YAML or XML with K1 D1 K2 D2 R T (as stereoCalibrate's
  results are saved; M1 / M2, the names of OpenCV's stereo sample, stand for
  K1 / K2): raw cameras that the server rectifies. `distortion_model`
  (plumb_bob, rational_polynomial, equidistant) says how D is read; without
  it 5 or 8 coefficients are OpenCV's model and 4 are refused as ambiguous
  (cv::fisheye writes 4, OpenCV's other calibrations 5 or more).
  image_width / image_height or imageSize give the calibration's size,
  `length_unit: m` its unit.
- Middlebury calib.txt (cam0, cam1, baseline in mm, width, height, ndisp):
  already rectified; the baseline is converted to metres.
- KITTI calib_cam_to_cam.txt (P_rect_02, P_rect_03, S_rect_02): already
  rectified, baseline in metres; with K D R T S of cameras 02 and 03 also the
  raw cameras (`unrectified`: R = R_03 R_02^T, T = T_03 - R T_02), which
  for_images() picks for images of their size.
Calibration.read_pair() reads calibrations of two files: ROS camera_info YAML
of the left and the right camera (from_ros: R = R2^T R1, T = R2^T
(P2[0,3] / P2[0,0], 0, 0) in metres; identity R and zero D on both: already
rectified), or OpenCV's stereo_calib sample (intrinsics.yml, extrinsics.yml).
Malformed, incomplete or half-understood files raise ValueError naming the
file and the entry.
"""
from __future__ import annotations

import os
import re
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass, field
from typing import Dict, Optional, Tuple, Union

import numpy as np

from depth_client._proto.depth.v1 import depth_service_pb2 as pb

# How D is read: the wire's DistortionModel by the names files use ("" =
# OpenCV's model by count), each with the coefficient counts it takes.
DISTORTION_MODELS = {
    "": (pb.DISTORTION_MODEL_UNSPECIFIED, (0, 4, 5, 8), "k1 k2 p1 p2 [k3 [k4 k5 k6]]"),
    "plumb_bob": (pb.DISTORTION_MODEL_PLUMB_BOB, (0, 4, 5), "k1 k2 p1 p2 [k3]"),
    "rational_polynomial": (pb.DISTORTION_MODEL_RATIONAL_POLYNOMIAL, (0, 8),
                            "k1 k2 p1 p2 k3 k4 k5 k6"),
    "equidistant": (pb.DISTORTION_MODEL_EQUIDISTANT, (4,), "k1 k2 k3 k4"),
}

METRES = "m"

PathLike = Union[str, "os.PathLike[str]"]


def _alternatives(counts) -> str:
    head = ", ".join(str(c) for c in counts[:-1])
    return f"{head} or {counts[-1]}" if head else str(counts[-1])


def _model(name: str, field_name: str = "distortion_model") -> str:
    if not isinstance(name, str) or name not in DISTORTION_MODELS:
        raise ValueError(f"{field_name}: unknown distortion model {name!r}; known: "
                         "plumb_bob, rational_polynomial, equidistant")
    return name


def _matrix(value, shape, name: str) -> np.ndarray:
    array = np.asarray(value, dtype=np.float64)
    if array.size != int(np.prod(shape)):
        raise ValueError(f"{name}: expected {int(np.prod(shape))} values, got shape {array.shape}")
    array = array.reshape(shape)
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name}: values must be finite")
    return array


def _camera(k, d, model: str, k_name: str, d_name: str) -> Tuple[np.ndarray, np.ndarray]:
    k = _matrix(k, (3, 3), k_name)
    array = np.zeros(0) if d is None else np.asarray(d, dtype=np.float64).ravel()
    _, counts, coefficients = DISTORTION_MODELS[model]
    if array.size not in counts:
        named = f", {model}" if model else ""
        raise ValueError(f"{d_name}: expected {_alternatives(counts)} coefficients "
                         f"({coefficients}{named}), got {array.size}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{d_name}: values must be finite")
    for label, v in (("fx", k[0, 0]), ("fy", k[1, 1])):
        if not v > 0:
            raise ValueError(f"{k_name}.{label}: must be > 0, got {v}")
    return k, array


def _image_size(width, height, name: str) -> Tuple[int, int]:
    try:
        w, h = float(width), float(height)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: {width} x {height} is not an image size") from None
    if not (1 <= w <= 1 << 20 and 1 <= h <= 1 << 20 and w.is_integer() and h.is_integer()):
        raise ValueError(f"{name}: {width} x {height} is not an image size "
                         "(positive whole pixels)")
    return int(w), int(h)


@dataclass(frozen=True, eq=False)
class Calibration:
    """Both cameras, OpenCV's conventions: x_right = R x_left + T, T in the
    length unit depth and points come back in (`length_unit`, "m" when known
    to be metres, "" when unknown)."""

    k1: np.ndarray
    d1: np.ndarray
    k2: np.ndarray
    d2: np.ndarray
    r: np.ndarray
    t: np.ndarray
    # Images already row-aligned: the server does not remap them.
    rectified: bool = False
    # How d1 and d2 are read: a DISTORTION_MODELS name ("" = by count).
    distortion_model: str = ""
    # (width, height) the calibration was made at; the server refuses images
    # of another size. None = not checked.
    image_size: Optional[Tuple[int, int]] = None
    length_unit: str = ""
    # Middlebury's ndisp (a bound on the disparity range); 0 = not given.
    disparity_levels: int = 0
    # Where it was read from, for messages; "" when built in code.
    source: str = field(default="", compare=False)
    # KITTI's raw cameras beside these rectified ones, when the file has them.
    unrectified: Optional["Calibration"] = field(default=None, compare=False)

    @classmethod
    def from_opencv(cls, K1, D1, K2, D2, R, T, *, rectified: bool = False,
                    distortion_model: str = "", image_size: Optional[Tuple[int, int]] = None,
                    length_unit: str = "", disparity_levels: int = 0) -> "Calibration":
        """From stereoCalibrate's outputs (numpy of any layout, or nested
        lists). ValueError naming the matrix for wrong sizes, non-finite
        values, fx/fy <= 0 or a coefficient count that does not fit
        `distortion_model`."""
        model = _model(distortion_model)
        k1, d1 = _camera(K1, D1, model, "K1", "D1")
        k2, d2 = _camera(K2, D2, model, "K2", "D2")
        size = None if image_size is None else _image_size(*image_size, "image_size")
        if isinstance(disparity_levels, bool) or not isinstance(disparity_levels, int) \
                or disparity_levels < 0:
            raise ValueError(f"disparity_levels: must be an integer >= 0, got {disparity_levels!r}")
        return cls(k1=k1, d1=d1, k2=k2, d2=d2, r=_matrix(R, (3, 3), "R"),
                   t=_matrix(T, (3,), "T"), rectified=bool(rectified), distortion_model=model,
                   image_size=size, length_unit=str(length_unit),
                   disparity_levels=disparity_levels)

    @classmethod
    def rectified_pair(cls, fx: float, fy: float, cx_left: float, cx_right: float, cy: float,
                       baseline: float, **details) -> "Calibration":
        """Row-aligned cameras `baseline` apart along x (the right one to the
        right); cx_right - cx_left is Middlebury's doffs. `details`:
        from_opencv's image_size, length_unit, disparity_levels."""
        k1 = [[fx, 0, cx_left], [0, fy, cy], [0, 0, 1]]
        k2 = [[fx, 0, cx_right], [0, fy, cy], [0, 0, 1]]
        return cls.from_opencv(k1, None, k2, None, np.eye(3), [-baseline, 0, 0], rectified=True,
                               **details)

    @classmethod
    def read(cls, path: PathLike) -> "Calibration":
        """Reads any of the formats above, told apart by content."""
        name, text = _read_text(path)
        stripped = text.lstrip()
        if stripped.startswith("<?xml") or stripped.startswith("<opencv_storage"):
            reader = _read_opencv_xml
        elif stripped.startswith("%YAML") or "!!opencv-matrix" in text:
            reader = _read_opencv_yaml
        elif re.search(r"^\s*cam0\s*=", text, re.M):
            reader = _read_middlebury
        elif re.search(r"^\s*P_rect_02\s*:", text, re.M):
            reader = _read_kitti
        elif _is_ros(text):
            raise ValueError(f"calibration {name}: a ROS camera_info holds one camera; give the "
                             "left and the right file (read_pair, from_ros)")
        else:
            raise ValueError(f"calibration {name}: neither OpenCV YAML/XML with K1 D1 K2 D2 R T, "
                             "Middlebury calib.txt nor KITTI calib_cam_to_cam.txt")
        try:
            calibration = reader(text)
        except ValueError as e:
            raise ValueError(f"calibration {name}: {e}") from None
        return _with_source(calibration, name)

    @classmethod
    def read_pair(cls, first: PathLike, second: PathLike) -> "Calibration":
        """A calibration of two files: ROS camera_info (left, right) or
        OpenCV's intrinsics.yml, extrinsics.yml."""
        (first_name, first_text), (second_name, second_text) = _read_text(first), _read_text(second)
        if _is_ros(first_text) or _is_ros(second_text):
            return cls.from_ros(first, second)
        names = f"{first_name},{second_name}"
        try:
            intrinsics, _ = _opencv_entries(first_text)
            extrinsics, _ = _opencv_entries(second_text)
        except ValueError as e:
            raise ValueError(f"calibration {names}: {e}") from None
        for name in ("R", "T"):
            if name not in extrinsics:
                raise ValueError(f"calibration {second_name}: no {name} matrix (the second file "
                                 "holds the extrinsics)")
        try:
            calibration = _opencv_calibration({**extrinsics, **intrinsics}, {})
        except ValueError as e:
            raise ValueError(f"calibration {names}: {e}") from None
        return _with_source(calibration, names)

    @classmethod
    def from_ros(cls, left: PathLike, right: PathLike) -> "Calibration":
        """The stereo pair of two ROS camera_info YAML files, in metres."""
        cameras = []
        for path in (left, right):
            name, text = _read_text(path)
            try:
                cameras.append(_ros_camera(text))
            except ValueError as e:
                raise ValueError(f"calibration {name}: {e}") from None
        names = f"{os.fspath(left)},{os.fspath(right)}"
        try:
            calibration = _ros_pair(*cameras)
        except ValueError as e:
            raise ValueError(f"calibration {names}: {e}") from None
        return _with_source(calibration, names)

    def for_images(self, width: int, height: int) -> "Calibration":
        """KITTI's raw cameras for images of their size (and not of the
        rectified size), else this calibration."""
        if self.unrectified is not None and self.unrectified.image_size == (width, height) \
                and self.image_size != (width, height):
            return self.unrectified
        return self

    @property
    def baseline(self) -> float:
        return float(np.linalg.norm(self.t))

    def to_proto(self) -> pb.StereoCalibration:
        model = DISTORTION_MODELS[self.distortion_model][0]

        def camera(k, d):
            return pb.CameraIntrinsics(fx=k[0, 0], fy=k[1, 1], cx=k[0, 2], cy=k[1, 2],
                                       distortion=d.tolist(), distortion_model=model)
        width, height = self.image_size or (0, 0)
        return pb.StereoCalibration(
            left=camera(self.k1, self.d1), right=camera(self.k2, self.d2),
            rotation=self.r.ravel().tolist(), translation=self.t.ravel().tolist(),
            rectified=self.rectified, image_width=width, image_height=height)


def _read_text(path: PathLike) -> Tuple[str, str]:
    name = os.fspath(path)
    try:
        with open(name, "r", encoding="utf-8", errors="replace") as f:
            return name, f.read()
    except OSError as e:
        raise ValueError(f"calibration: cannot read {name}: {e.strerror}") from e


def _with_source(calibration: Calibration, source: str) -> Calibration:
    return Calibration(calibration.k1, calibration.d1, calibration.k2, calibration.d2,
                       calibration.r, calibration.t, calibration.rectified,
                       calibration.distortion_model, calibration.image_size,
                       calibration.length_unit, calibration.disparity_levels, source,
                       calibration.unrectified)


def _is_ros(text: str) -> bool:
    return (re.search(r"^\s*camera_matrix:", text, re.M) is not None
            and re.search(r"^\s*projection_matrix:", text, re.M) is not None)


def _top_level(text: str) -> Dict[str, str]:
    """A YAML document's top-level keys, each with the text under it."""
    entries: Dict[str, str] = {}
    key = None
    for line in text.splitlines():
        if not line.strip() or line.lstrip().startswith("#") or line.startswith("%") \
                or line.strip() == "---":
            continue
        if not line[0].isspace():
            key, _, value = line.partition(":")
            key = key.strip()
            entries[key] = value.strip()
        elif key is not None:
            entries[key] += "\n" + line.strip()
    return entries


def _ros_matrix(entries: Dict[str, str], name: str, rows: int, cols: int) -> np.ndarray:
    if name not in entries:
        raise ValueError(f"no {name}")
    block = entries[name]
    r = re.search(r"^rows:\s*(\S+)", block, re.M)
    c = re.search(r"^cols:\s*(\S+)", block, re.M)
    data = re.search(r"^data:\s*\[([^\]]*)\]", block, re.M | re.S)
    if not data:
        raise ValueError(f"{name}: expected rows, cols and data: [...]")
    numbers = data.group(1).replace(",", " ")
    values = _parse_values(numbers, len(numbers.split()), name)
    got_r = r.group(1) if r else "?"
    got_c = c.group(1) if c else "?"
    ok = r and c and got_r.isdigit() and got_c.isdigit() and int(got_r) * int(got_c) == values.size
    if not ok or (rows and (int(got_r), int(got_c)) != (rows, cols)):
        wanted = f"{rows}x{cols}" if rows else "rows x cols"
        raise ValueError(f"{name}: expected {wanted} values, got rows {got_r}, cols {got_c} and "
                         f"{values.size} values")
    return values.reshape(rows, cols) if rows else values


def _ros_camera(text: str) -> dict:
    entries = _top_level(text)
    if "image_width" not in entries or "image_height" not in entries:
        raise ValueError("image_width, image_height: give both, as whole numbers")
    size = _image_size(entries["image_width"], entries["image_height"],
                       "image_width, image_height")
    if "distortion_model" not in entries:
        raise ValueError("no distortion_model")
    model = _model(entries["distortion_model"].strip('"'))
    if model == "":
        raise ValueError("distortion_model: unknown distortion model ''")
    k, d = _camera(_ros_matrix(entries, "camera_matrix", 3, 3),
                   _ros_matrix(entries, "distortion_coefficients", 0, 0), model,
                   "camera_matrix", "distortion_coefficients")
    rect = _ros_matrix(entries, "rectification_matrix", 3, 3)
    if np.abs(rect.T @ rect - np.eye(3)).max() > 1e-4:
        raise ValueError("rectification_matrix: not a rotation")
    projection = _ros_matrix(entries, "projection_matrix", 3, 4)
    if not projection[0, 0] > 0:
        raise ValueError("projection_matrix: fx' must be > 0")
    return dict(k=k, d=d, r=rect, p=projection, model=model, size=size)


def _ros_pair(left: dict, right: dict) -> Calibration:
    if right["size"] != left["size"]:
        raise ValueError("right image_width, image_height: {}x{} differs from the left "
                         "camera's {}x{}".format(*right["size"], *left["size"]))
    if right["model"] != left["model"]:
        raise ValueError(f"right distortion_model: {right['model']} differs from the left's "
                         f"{left['model']} (a pair shares one model)")
    if abs(left["p"][0, 3]) > 1e-9 * left["p"][0, 0]:
        raise ValueError(f"left projection_matrix: Tx = {left['p'][0, 3]} is not 0: give the "
                         "left camera's file first, then the right's")
    tx = right["p"][0, 3] / right["p"][0, 0]
    if not tx < 0:
        raise ValueError(f"right projection_matrix: Tx / fx' = {tx} must be < 0 (the right "
                         "camera right of the left one; files swapped?)")
    r = right["r"].T @ left["r"]
    t = right["r"].T @ np.array([tx, 0.0, 0.0])
    rectified = (np.abs(left["r"] - np.eye(3)).max() < 1e-9
                 and np.abs(right["r"] - np.eye(3)).max() < 1e-9
                 and not left["d"].any() and not right["d"].any())
    return Calibration.from_opencv(
        left["k"], None if rectified else left["d"], right["k"],
        None if rectified else right["d"], r, t, rectified=rectified,
        distortion_model="" if rectified else left["model"], image_size=left["size"],
        length_unit=METRES)


def _opencv_calibration(matrices: Dict[str, np.ndarray], scalars: Dict[str, str]) -> Calibration:
    def pick(*names: str) -> np.ndarray:
        for n in names:
            if n in matrices:
                return matrices[n]
        raise ValueError(f"no {' or '.join(names)} matrix")
    model = _model(scalars["distortion_model"]) if "distortion_model" in scalars else None
    cameras = []
    for index in ("1", "2"):
        k, d = _camera(pick("K" + index, "M" + index), pick("D" + index), model or "",
                       "K" + index, "D" + index)
        if model is None and d.size == 4:
            raise ValueError(f"D{index}: 4 coefficients are ambiguous (cv::fisheye's k1 k2 k3 "
                             "k4, or k1 k2 p1 p2); say which with distortion_model: "
                             "equidistant or plumb_bob")
        cameras.append((k, d))
    size = None
    if "image_width" in scalars or "image_height" in scalars:
        if "image_width" not in scalars or "image_height" not in scalars:
            raise ValueError("image_width, image_height: give both, as whole numbers")
        size = _image_size(scalars["image_width"], scalars["image_height"],
                           "image_width, image_height")
    elif "imageSize" in scalars:
        values = scalars["imageSize"].strip("[] ").replace(",", " ").split()
        if len(values) != 2:
            raise ValueError("imageSize: expected [ width, height ]")
        size = _image_size(values[0], values[1], "imageSize")
    (k1, d1), (k2, d2) = cameras
    return Calibration.from_opencv(k1, d1, k2, d2, pick("R"), pick("T"),
                                   distortion_model=model or "", image_size=size,
                                   length_unit=scalars.get("length_unit", ""))


_YAML_SCALARS = ("distortion_model", "image_width", "image_height", "imageSize", "length_unit")


def _opencv_entries(text: str) -> Tuple[Dict[str, np.ndarray], Dict[str, str]]:
    """A FileStorage document's matrices and scalars, YAML or XML."""
    stripped = text.lstrip()
    if stripped.startswith("<?xml") or stripped.startswith("<opencv_storage"):
        return _opencv_xml_entries(text)
    return _opencv_yaml_entries(text)


def _read_opencv_yaml(text: str) -> Calibration:
    return _opencv_calibration(*_opencv_yaml_entries(text))


def _read_opencv_xml(text: str) -> Calibration:
    return _opencv_calibration(*_opencv_xml_entries(text))


def _opencv_yaml_entries(text: str) -> Tuple[Dict[str, np.ndarray], Dict[str, str]]:
    # cv::FileStorage writes each matrix as a tagged mapping:
    #   NAME: !!opencv-matrix
    #      rows: 3
    #      cols: 3
    #      dt: d
    #      data: [ ... ]
    pattern = re.compile(r"^(\w+):\s*!!opencv-matrix\s*rows:\s*(\d+)\s*cols:\s*(\d+)\s*"
                         r"dt:\s*\w+\s*data:\s*\[([^\]]*)\]", re.M)
    matrices = {}
    for name, rows, cols, data in pattern.findall(text):
        matrices[name] = _parse_values(data.replace(",", " "), int(rows) * int(cols), name)
    scalars = {}
    for name, value in re.findall(r"^(\w+):[ \t]*(\S[^\n]*?)[ \t]*$", text, re.M):
        if name in _YAML_SCALARS:
            scalars[name] = value.strip('"')
    return matrices, scalars


def _opencv_xml_entries(text: str) -> Tuple[Dict[str, np.ndarray], Dict[str, str]]:
    try:
        root = ElementTree.fromstring(text)
    except ElementTree.ParseError as e:
        raise ValueError(f"not well-formed XML: {e}") from None
    matrices, scalars = {}, {}
    for node in root:
        if node.get("type_id") == "opencv-matrix":
            rows, cols = int(node.findtext("rows", "0")), int(node.findtext("cols", "0"))
            matrices[node.tag] = _parse_values(node.findtext("data", ""), rows * cols, node.tag)
        elif node.tag in _YAML_SCALARS:
            scalars[node.tag] = (node.text or "").strip().strip('"')
    return matrices, scalars


def _parse_values(text: str, count: int, name: str) -> np.ndarray:
    try:
        values = np.array([float(v) for v in text.split()], dtype=np.float64)
    except ValueError:
        raise ValueError(f"{name}: values are not numbers") from None
    if values.size != count or not np.all(np.isfinite(values)):
        raise ValueError(f"{name}: expected {count} finite values, got {values.size}")
    return values


def _entries(text: str, separator: str) -> Dict[str, str]:
    """"key<separator>value" lines; later duplicates win."""
    entries = {}
    for line in text.splitlines():
        key, sep, value = line.partition(separator)
        if sep:
            entries[key.strip()] = value.strip()
    return entries


def _entry(entries: Dict[str, str], key: str, count: int) -> np.ndarray:
    if key not in entries:
        raise ValueError(f"no {key} entry")
    return _parse_values(re.sub(r"[\[\];,]", " ", entries[key]), count, key)


def _read_middlebury(text: str) -> Calibration:
    # cam0=[f 0 cx; 0 f cy; 0 0 1], cam1 likewise, baseline=mm, doffs = cx1 - cx0.
    entries = _entries(text, "=")
    cam0 = _entry(entries, "cam0", 9)
    cam1 = _entry(entries, "cam1", 9)
    baseline_mm = float(_entry(entries, "baseline", 1)[0])
    if not baseline_mm > 0:
        raise ValueError(f"baseline: must be > 0 (millimetres), got {baseline_mm}")
    # Rectified: one focal length and one cy for both views.
    for index, name in ((0, "fx"), (4, "fy"), (5, "cy")):
        if abs(cam1[index] - cam0[index]) > 1e-6 * abs(cam0[index]) + 1e-9:
            raise ValueError(f"cam1.{name}: {cam1[index]} differs from cam0's {cam0[index]} "
                             "(not a rectified pair)")
    if "doffs" in entries:
        doffs = float(_entry(entries, "doffs", 1)[0])
        if abs(doffs - (cam1[2] - cam0[2])) > 1e-2:
            raise ValueError(f"doffs: {doffs} is not cam1's cx - cam0's cx = {cam1[2] - cam0[2]}")
    size = None
    if "width" in entries or "height" in entries:
        width = _entry(entries, "width", 1)[0]
        height = _entry(entries, "height", 1)[0]
        size = _image_size(width, height, "width, height")
    levels = 0
    if "ndisp" in entries:
        ndisp = float(_entry(entries, "ndisp", 1)[0])
        if not (ndisp >= 1 and ndisp.is_integer()):
            raise ValueError(f"ndisp: {ndisp} is not a positive whole number of pixels")
        levels = int(ndisp)
    return Calibration.rectified_pair(cam0[0], cam0[4], cam0[2], cam1[2], cam0[5],
                                      baseline_mm / 1000.0, image_size=size,
                                      length_unit=METRES, disparity_levels=levels)


def _read_kitti(text: str) -> Calibration:
    # P_rect_0i = K [I | t_i] with t_i = -(position of camera i) along x, in metres.
    entries = _entries(text, ":")
    left = _entry(entries, "P_rect_02", 12).reshape(3, 4)
    right = _entry(entries, "P_rect_03", 12).reshape(3, 4)
    fx = left[0, 0]
    if not fx > 0:
        raise ValueError(f"P_rect_02.fx: must be > 0, got {fx}")
    baseline = (left[0, 3] - right[0, 3]) / fx
    if not baseline > 0:
        raise ValueError("P_rect_03: the right camera must sit right of the left one "
                         f"(baseline {baseline})")
    size = None
    if "S_rect_02" in entries:
        size = _image_size(*_entry(entries, "S_rect_02", 2), "S_rect_02")
    rectified = Calibration.rectified_pair(fx, left[1, 1], left[0, 2], right[0, 2], left[1, 2],
                                           baseline, image_size=size, length_unit=METRES)
    raw = _kitti_raw(entries)
    if raw is None:
        return rectified
    return Calibration(rectified.k1, rectified.d1, rectified.k2, rectified.d2, rectified.r,
                       rectified.t, rectified.rectified, rectified.distortion_model,
                       rectified.image_size, rectified.length_unit, unrectified=raw)


_KITTI_RAW = (("K_02", 9), ("D_02", 5), ("R_02", 9), ("T_02", 3), ("S_02", 2),
              ("K_03", 9), ("D_03", 5), ("R_03", 9), ("T_03", 3), ("S_03", 2))


def _kitti_raw(entries: Dict[str, str]) -> Optional[Calibration]:
    """Cameras 02 and 03 before rectification: x_i = R_0i x_0 + T_0i."""
    if not any(key in entries for key, _ in _KITTI_RAW):
        return None
    values = {}
    for key, count in _KITTI_RAW:
        if key not in entries:
            raise ValueError(f"no {key} entry (the raw cameras need K, D, R, T and S of 02 "
                             "and 03)")
        values[key] = _entry(entries, key, count)
    size = _image_size(*values["S_02"], "S_02")
    if tuple(values["S_03"]) != tuple(values["S_02"]):
        raise ValueError("S_03: differs from S_02")
    r02, r03 = values["R_02"].reshape(3, 3), values["R_03"].reshape(3, 3)
    r = r03 @ r02.T
    t = values["T_03"] - r @ values["T_02"]
    k1, d1 = _camera(values["K_02"], values["D_02"], "", "K_02", "D_02")
    k2, d2 = _camera(values["K_03"], values["D_03"], "", "K_03", "D_03")
    return Calibration.from_opencv(k1, d1, k2, d2, r, t, image_size=size, length_unit=METRES)
