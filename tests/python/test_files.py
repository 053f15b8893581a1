"""depth_client.files: the map files depthctl writes."""
import cv2
import numpy as np
import pytest

from conftest import OPENCV_DATA
from depth_client.files import quantize_png16


def test_png16_values_beyond_the_format_are_invalid_not_saturated():
    values = np.array([[1.0 / 512, 1000.0, np.nan, 0.75],
                       [65535.0 / 256, 255.999, np.inf, -3.0]], np.float32)
    stored = quantize_png16(values, 256)
    np.testing.assert_array_equal(stored, [[1, 0, 0, 192], [65535, 0, 0, 0]])


def test_aloe_at_scale_512_has_no_saturated_pixel():
    gt = cv2.imread(str(OPENCV_DATA / "aloeGT.png"), cv2.IMREAD_GRAYSCALE)
    if gt is None:
        pytest.skip("opencv-doc's Aloe pair is not installed")
    stored = quantize_png16(gt.astype(np.float32), 512)
    beyond = gt.astype(np.float64) * 512 > 65535
    assert not (stored == 65535).any()
    assert beyond.any() and (stored[beyond] == 0).all()
    np.testing.assert_array_equal(stored[~beyond], gt[~beyond].astype(np.uint16) * 512)
