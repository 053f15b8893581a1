"""Map files as depthctl writes them: PFM, KITTI-style 16-bit PNG, colour previews.

PFM needs numpy only; the PNG files and previews use OpenCV's Python module
(Debian: python3-opencv), imported when first needed, so that the previews
are OpenCV's own TURBO colormap, as depthctl's. Errors: OSError for files
that cannot be written or read, ValueError for malformed contents.
"""
from __future__ import annotations

import re
from typing import Optional

import numpy as np

from depth_client.wire import DEFAULT_PNG16_SCALE


def _cv2():
    try:
        import cv2
    except ImportError as e:
        raise RuntimeError("PNG files and colour previews need OpenCV's Python module "
                           "(Debian: python3-opencv)") from e
    return cv2


def write_pfm(path: str, image: np.ndarray) -> None:
    """Grayscale "Pf", little-endian (scale -1), rows bottom to top."""
    if image.ndim != 2:
        raise ValueError(f"{path}: a PFM map must be HxW, got shape {image.shape}")
    with open(path, "wb") as f:
        f.write(f"Pf\n{image.shape[1]} {image.shape[0]}\n-1\n".encode())
        f.write(np.ascontiguousarray(image[::-1], dtype="<f4").tobytes())


def read_pfm(path: str) -> np.ndarray:
    """A grayscale PFM of either byte order as float32 HxW."""
    with open(path, "rb") as f:
        data = f.read()
    header = re.match(rb"(\S+)\s+(\d+)\s+(\d+)\s+(\S+)\s", data)
    if header is None or header.group(1) != b"Pf":
        raise ValueError(f"{path} is not a valid grayscale PFM file")
    width, height = int(header.group(2)), int(header.group(3))
    scale = float(header.group(4))
    count = width * height
    if scale == 0 or len(data) < header.end() + 4 * count:
        raise ValueError(f"{path} is not a valid grayscale PFM file")
    dtype = "<f4" if scale < 0 else ">f4"
    rows = np.frombuffer(data, dtype=dtype, count=count, offset=header.end())
    return rows.reshape(height, width)[::-1].astype(np.float32)


def quantize_png16(image: np.ndarray, scale: float = DEFAULT_PNG16_SCALE) -> np.ndarray:
    """value x scale rounded (half away from zero); values <= 0, non-finite
    ones and those beyond 65535 once scaled are 0 (invalid, as in KITTI's
    format), as the server's PNG16 maps."""
    with np.errstate(invalid="ignore", over="ignore"):
        stored = np.floor(image.astype(np.float64) * scale + 0.5)
        valid = np.isfinite(stored) & (stored > 0) & (stored <= 65535)
    return np.where(valid, stored, 0).astype(np.uint16)


def write_png16(path: str, image: np.ndarray, scale: float = DEFAULT_PNG16_SCALE) -> None:
    if not _cv2().imwrite(path, quantize_png16(image, scale)):
        raise OSError(f"cannot write {path}")


def read_ground_truth(path: str, scale: float) -> np.ndarray:
    """An 8- or 16-bit ground-truth disparity image: stored / scale, 0 = unknown."""
    cv2 = _cv2()
    stored = cv2.imread(path, cv2.IMREAD_ANYDEPTH | cv2.IMREAD_GRAYSCALE)
    if stored is None or stored.dtype not in (np.uint8, np.uint16):
        raise ValueError(f"{path} is not an 8- or 16-bit ground-truth image")
    return stored.astype(np.float32) / np.float32(scale)


def colorize(image: np.ndarray, *, min_value: Optional[float] = None,
             max_value: Optional[float] = None, nonpositive_invalid: bool = True) -> np.ndarray:
    """A BGR uint8 TURBO preview: [min, max] (default: of the valid pixels)
    over the colormap, invalid pixels (non-finite; <= 0 when
    `nonpositive_invalid`) black."""
    cv2 = _cv2()
    with np.errstate(invalid="ignore"):
        valid = np.isfinite(image) & ((image > 0) if nonpositive_invalid else True)
    if not valid.any():
        return np.zeros(image.shape + (3,), dtype=np.uint8)
    lo = np.float32(image[valid].min() if min_value is None else min_value)
    hi = np.float32(image[valid].max() if max_value is None else max_value)
    span = float(hi - lo) if hi > lo else 1.0
    # As cv::Mat::convertTo to 8 bits: float32 v * a + b, rounded, saturated.
    with np.errstate(invalid="ignore", over="ignore"):
        scaled = image * np.float32(255.0 / span) + np.float32(-lo * 255.0 / span)
        gray = np.clip(np.rint(np.nan_to_num(scaled, nan=0.0)), 0, 255).astype(np.uint8)
    color = cv2.applyColorMap(gray, cv2.COLORMAP_TURBO)
    color[~valid] = 0
    return color


def write_color(path: str, image: np.ndarray, **options) -> None:
    if not _cv2().imwrite(path, colorize(image, **options)):
        raise OSError(f"cannot write {path}")
