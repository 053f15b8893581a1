"""Stereo calibrations: from OpenCV matrices or the files `depthctl --calib` reads.

Calibration.read() tells the formats apart by content:
- OpenCV FileStorage YAML or XML with K1 D1 K2 D2 R T (as stereoCalibrate's
  results are saved; M1 / M2, the name OpenCV's stereo sample uses, are
  accepted for K1 / K2): raw cameras that the server rectifies.
- Middlebury calib.txt (cam0, cam1, baseline in mm): already rectified; the
  baseline is converted to metres, so depth comes in metres.
- KITTI calib_cam_to_cam.txt (P_rect_02, P_rect_03, cameras 2 and 3): already
  rectified, baseline in metres.
Malformed or incomplete files raise ValueError naming the file and the entry.
"""
from __future__ import annotations

import os
import re
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass, field
from typing import Dict, Union

import numpy as np

from depth_client._proto.depth.v1 import depth_service_pb2 as pb

# OpenCV's distortion vectors: k1 k2 p1 p2 [k3 [k4 k5 k6]].
_DISTORTION_LENGTHS = (0, 4, 5, 8)


def _matrix(value, shape, name: str) -> np.ndarray:
    array = np.asarray(value, dtype=np.float64)
    if array.size != int(np.prod(shape)):
        raise ValueError(f"{name}: expected {'x'.join(map(str, shape))} values, "
                         f"got shape {array.shape}")
    array = array.reshape(shape)
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name}: values must be finite")
    return array


def _distortion(value, name: str) -> np.ndarray:
    array = np.zeros(0) if value is None else np.asarray(value, dtype=np.float64).ravel()
    if array.size not in _DISTORTION_LENGTHS:
        raise ValueError(f"{name}: expected 0, 4, 5 or 8 coefficients, got {array.size}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name}: values must be finite")
    return array


def _intrinsics(k: np.ndarray, distortion: np.ndarray, name: str) -> pb.CameraIntrinsics:
    for label, v in (("fx", k[0, 0]), ("fy", k[1, 1])):
        if not v > 0:
            raise ValueError(f"{name}.{label}: must be > 0, got {v}")
    return pb.CameraIntrinsics(fx=k[0, 0], fy=k[1, 1], cx=k[0, 2], cy=k[1, 2],
                               distortion=distortion.tolist())


@dataclass(frozen=True, eq=False)
class Calibration:
    """Both cameras, OpenCV's conventions: x_right = R x_left + T, T in the
    length unit depth and points come back in."""

    k1: np.ndarray
    d1: np.ndarray
    k2: np.ndarray
    d2: np.ndarray
    r: np.ndarray
    t: np.ndarray
    # Images already row-aligned: the server does not remap them.
    rectified: bool = False
    # Where it was read from, for messages; "" when built in code.
    source: str = field(default="", compare=False)

    @classmethod
    def from_opencv(cls, K1, D1, K2, D2, R, T, *, rectified: bool = False) -> "Calibration":
        """From stereoCalibrate's outputs (numpy or nested lists). ValueError
        naming the matrix for wrong sizes, non-finite values or fx/fy <= 0."""
        calibration = cls(k1=_matrix(K1, (3, 3), "K1"), d1=_distortion(D1, "D1"),
                          k2=_matrix(K2, (3, 3), "K2"), d2=_distortion(D2, "D2"),
                          r=_matrix(R, (3, 3), "R"), t=_matrix(T, (3,), "T"),
                          rectified=rectified)
        calibration.to_proto()  # Validates the intrinsics.
        return calibration

    @classmethod
    def rectified_pair(cls, fx: float, fy: float, cx_left: float, cx_right: float, cy: float,
                       baseline: float) -> "Calibration":
        """Row-aligned cameras `baseline` apart along x (the right one to the
        right); cx_right - cx_left is Middlebury's doffs."""
        k1 = [[fx, 0, cx_left], [0, fy, cy], [0, 0, 1]]
        k2 = [[fx, 0, cx_right], [0, fy, cy], [0, 0, 1]]
        return cls.from_opencv(k1, None, k2, None, np.eye(3), [-baseline, 0, 0], rectified=True)

    @classmethod
    def read(cls, path: Union[str, "os.PathLike[str]"]) -> "Calibration":
        """Reads any of the formats above, told apart by content."""
        name = os.fspath(path)
        try:
            with open(name, "r", encoding="utf-8", errors="replace") as f:
                text = f.read()
        except OSError as e:
            raise ValueError(f"calibration: cannot read {name}: {e.strerror}") from e
        stripped = text.lstrip()
        if stripped.startswith("<?xml") or stripped.startswith("<opencv_storage"):
            reader = _read_opencv_xml
        elif stripped.startswith("%YAML") or "!!opencv-matrix" in text:
            reader = _read_opencv_yaml
        elif re.search(r"^\s*cam0\s*=", text, re.M):
            reader = _read_middlebury
        elif re.search(r"^\s*P_rect_02\s*:", text, re.M):
            reader = _read_kitti
        else:
            raise ValueError(f"calibration: {name} is neither OpenCV YAML/XML with K1 D1 K2 D2 "
                             "R T, Middlebury calib.txt nor KITTI calib_cam_to_cam.txt")
        try:
            calibration = reader(text)
        except ValueError as e:
            raise ValueError(f"calibration {name}: {e}") from None
        return cls(calibration.k1, calibration.d1, calibration.k2, calibration.d2,
                   calibration.r, calibration.t, calibration.rectified, name)

    @property
    def baseline(self) -> float:
        return float(np.linalg.norm(self.t))

    def to_proto(self) -> pb.StereoCalibration:
        return pb.StereoCalibration(
            left=_intrinsics(self.k1, self.d1, "calibration.left"),
            right=_intrinsics(self.k2, self.d2, "calibration.right"),
            rotation=self.r.ravel().tolist(), translation=self.t.ravel().tolist(),
            rectified=self.rectified)


def _opencv_matrices(matrices: Dict[str, np.ndarray]) -> Calibration:
    def pick(*names: str) -> np.ndarray:
        for n in names:
            if n in matrices:
                return matrices[n]
        raise ValueError(f"no {' or '.join(names)} matrix")
    return Calibration.from_opencv(pick("K1", "M1"), pick("D1"), pick("K2", "M2"), pick("D2"),
                                   pick("R"), pick("T"))


def _read_opencv_yaml(text: str) -> Calibration:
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
    return _opencv_matrices(matrices)


def _read_opencv_xml(text: str) -> Calibration:
    try:
        root = ElementTree.fromstring(text)
    except ElementTree.ParseError as e:
        raise ValueError(f"not well-formed XML: {e}") from None
    matrices = {}
    for node in root:
        if node.get("type_id") != "opencv-matrix":
            continue
        rows, cols = int(node.findtext("rows", "0")), int(node.findtext("cols", "0"))
        matrices[node.tag] = _parse_values(node.findtext("data", ""), rows * cols, node.tag)
    return _opencv_matrices(matrices)


def _parse_values(text: str, count: int, name: str) -> np.ndarray:
    try:
        values = np.array([float(v) for v in text.split()], dtype=np.float64)
    except ValueError:
        raise ValueError(f"{name}: values are not numbers") from None
    if values.size != count:
        raise ValueError(f"{name}: {values.size} values, expected {count}")
    return values


def _entries(text: str, separator: str) -> Dict[str, str]:
    entries = {}
    for line in text.splitlines():
        key, sep, value = line.partition(separator)
        if sep:
            entries[key.strip()] = value.strip()
    return entries


def _read_middlebury(text: str) -> Calibration:
    # cam0=[f 0 cx; 0 f cy; 0 0 1], cam1 likewise, baseline=mm, doffs = cx1 - cx0.
    entries = _entries(text, "=")
    cams = []
    for name in ("cam0", "cam1"):
        if name not in entries:
            raise ValueError(f"no {name}")
        cams.append(_parse_values(entries[name].strip("[]").replace(";", " "), 9, name)
                    .reshape(3, 3))
    if "baseline" not in entries:
        raise ValueError("no baseline")
    baseline_m = float(_parse_values(entries["baseline"], 1, "baseline")[0]) / 1000.0
    return Calibration.rectified_pair(cams[0][0, 0], cams[0][1, 1], cams[0][0, 2],
                                      cams[1][0, 2], cams[0][1, 2], baseline_m)


def _read_kitti(text: str) -> Calibration:
    # P_rect_0i = K [I | t_i] with t_i = -(position of camera i) along x, in metres.
    entries = _entries(text, ":")
    projections = []
    for name in ("P_rect_02", "P_rect_03"):
        if name not in entries:
            raise ValueError(f"no {name}")
        projections.append(_parse_values(entries[name], 12, name).reshape(3, 4))
    left, right = projections
    baseline = (left[0, 3] - right[0, 3]) / left[0, 0]
    return Calibration.rectified_pair(left[0, 0], left[1, 1], left[0, 2], right[0, 2],
                                      left[1, 2], baseline)
