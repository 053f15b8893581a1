"""Calibrated requests against a real server: depth and point clouds in the
calibration's unit (issue 16's server-side rectification)."""
import numpy as np
import pytest

from conftest import OPENCV_DATA
from depth_client import Calibration, DepthClient


def test_rectified_calibration_gives_metric_depth_and_points(server, aloe):
    fx, baseline, doffs = 700.0, 0.16, 2.0
    import cv2
    height, width = cv2.imread(aloe[0]).shape[:2]
    calibration = Calibration.rectified_pair(fx, fx, width / 2, width / 2 + doffs, height / 2,
                                             baseline)
    with DepthClient(server.address) as client:
        result = client.estimate_stereo(*aloe, calibration=calibration,
                                        outputs=["disparity", "depth", "point_cloud"])
    assert result.depth.shape == (height, width) and result.depth.dtype == np.float32
    assert result.point_cloud.shape == (height, width, 3)
    assert result.point_cloud.dtype == np.float32
    valid = result.disparity > 0
    assert valid.mean() > 0.5
    # Z = f B / (d + doffs), in metres like the baseline; NaN where invalid.
    np.testing.assert_allclose(result.depth[valid],
                               fx * baseline / (result.disparity[valid] + doffs), rtol=1e-4)
    np.testing.assert_allclose(result.point_cloud[..., 2][valid], result.depth[valid], rtol=1e-4)
    assert np.isnan(result.point_cloud[~valid]).all()


def test_raw_calibration_is_rectified_by_the_server(server):
    left, right = OPENCV_DATA / "left01.jpg", OPENCV_DATA / "right01.jpg"
    if not left.is_file():
        pytest.skip("opencv-doc's chessboard pairs are not installed")
    k = np.array([[534.8, 0, 335.7], [0, 534.8, 240.7], [0, 0, 1]])
    calibration = Calibration.from_opencv(k, [0.29, -1.03, 0, 0, 0], k, [-0.17, -0.11, 0, 0, 0],
                                          np.eye(3), [-0.0333, 0, 0])
    with DepthClient(server.address) as client:
        result = client.estimate_stereo(left, right, calibration=calibration,
                                        outputs=["disparity", "depth", "point_cloud"],
                                        max_disparity=256)
    assert result.rectification is not None
    assert result.rectification.p1.shape == (3, 4) and result.rectification.q.shape == (4, 4)
    assert (result.rectification.width, result.rectification.height) == (640, 480)
    assert result.depth.shape == (480, 640)
    assert result.point_cloud.shape == (480, 640, 3)
