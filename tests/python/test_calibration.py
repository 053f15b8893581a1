"""Calibration building and file parsing, without a server."""
import numpy as np
import pytest

import cv2
from conftest import SOURCE_DIR
from depth_client import Calibration, proto

SHARED = SOURCE_DIR / "tests" / "client" / "testdata" / "calibration"

K1 = np.array([[534.8, 0, 335.7], [0, 534.8, 240.7], [0, 0, 1]])
D1 = np.array([0.296, -1.035, 0, 0, 0])
K2 = np.array([[534.8, 0, 334.6], [0, 534.8, 242.1], [0, 0, 1]])
D2 = np.array([-0.169, -0.112, 0, 0, 0])
R = cv2.Rodrigues(np.array([0.01, -0.02, 0.005]))[0]
T = np.array([-3.33, 0.04, -0.01])


def test_from_opencv_builds_the_proto_message():
    wire = Calibration.from_opencv(K1, D1, K2, D2, R, T.reshape(3, 1)).to_proto()
    assert (wire.left.fx, wire.left.fy, wire.left.cx, wire.left.cy) == (534.8, 534.8, 335.7, 240.7)
    assert list(wire.left.distortion) == D1.tolist()
    assert wire.right.cx == 334.6 and list(wire.right.distortion) == D2.tolist()
    np.testing.assert_array_equal(np.array(wire.rotation).reshape(3, 3), R)
    assert list(wire.translation) == T.tolist()
    assert not wire.rectified


@pytest.mark.parametrize("change, message", [
    (dict(K1=np.eye(2)), "K1"),
    (dict(D2=np.zeros(3)), "D2"),
    (dict(R=np.eye(3)[:2]), "R"),
    (dict(T=[1, 2]), "T"),
    (dict(T=[np.nan, 0, 0]), "T"),
    (dict(K2=np.diag([0.0, 500.0, 1.0])), "K2.fx"),
    (dict(D1=np.zeros(5), distortion_model="equidistant"), "D1: expected 4"),
    (dict(distortion_model="kannala"), "distortion_model"),
    (dict(image_size=(640, 0)), "image_size"),
])
def test_bad_matrices_are_value_errors_naming_them(change, message):
    args = dict(K1=K1, D1=D1, K2=K2, D2=D2, R=R, T=T)
    args.update(change)
    with pytest.raises(ValueError, match=message):
        Calibration.from_opencv(**args)


def _assert_same(calibration, k1=K1, d1=D1, k2=K2, d2=D2, r=R, t=T):
    for got, want in ((calibration.k1, k1), (calibration.d1, d1), (calibration.k2, k2),
                      (calibration.d2, d2), (calibration.r, r), (calibration.t, t)):
        np.testing.assert_allclose(got, np.asarray(want).reshape(got.shape), rtol=1e-15)


@pytest.mark.parametrize("suffix", [".yml", ".yaml", ".xml"])
def test_reads_opencv_filestorage_written_by_opencv(tmp_path, suffix):
    path = str(tmp_path / f"calib{suffix}")
    storage = cv2.FileStorage(path, cv2.FILE_STORAGE_WRITE)
    storage.write("image_width", 640)
    storage.write("image_height", 480)
    for name, value in (("K1", K1), ("D1", D1.reshape(1, 5)), ("K2", K2),
                        ("D2", D2.reshape(1, 5)), ("R", R), ("T", T.reshape(3, 1))):
        storage.write(name, value)
    storage.release()
    calibration = Calibration.read(path)
    _assert_same(calibration)
    assert not calibration.rectified and calibration.source == path
    assert calibration.length_unit == "" and calibration.image_size == (640, 480)


def test_opencv_sample_intrinsics_lack_the_extrinsics():
    path = "/usr/share/doc/opencv-doc/examples/data/intrinsics.yml"
    try:
        open(path).close()
    except OSError:
        pytest.skip("opencv-doc's intrinsics.yml is not installed")
    # OpenCV's stereo sample writes M1 D1 M2 D2 there and R T to extrinsics.yml.
    with pytest.raises(ValueError, match="no R matrix"):
        Calibration.read(path)


def test_reads_middlebury_calib_txt_as_rectified_metres(tmp_path):
    path = tmp_path / "calib.txt"
    path.write_text("cam0=[3997.684 0 1176.728; 0 3997.684 1011.728; 0 0 1]\n"
                    "cam1=[3997.684 0 1307.839; 0 3997.684 1011.728; 0 0 1]\n"
                    "doffs=131.111\nbaseline=193.001\nwidth=2964\nheight=1988\nndisp=280\n")
    calibration = Calibration.read(path)
    assert calibration.rectified
    wire = calibration.to_proto()
    assert (wire.left.fx, wire.left.cx, wire.right.cx, wire.left.cy) == \
        (3997.684, 1176.728, 1307.839, 1011.728)
    assert wire.right.cx - wire.left.cx == pytest.approx(131.111)  # doffs.
    np.testing.assert_allclose(calibration.t, [-0.193001, 0, 0])
    np.testing.assert_array_equal(calibration.r, np.eye(3))
    assert calibration.length_unit == "m"
    assert calibration.image_size == (2964, 1988)
    assert calibration.disparity_levels == 280
    assert (wire.image_width, wire.image_height) == (2964, 1988)


def test_reads_kitti_calib_cam_to_cam_as_rectified(tmp_path):
    path = tmp_path / "calib_cam_to_cam.txt"
    path.write_text(
        "calib_time: 09-Jan-2012 13:57:47\n"
        "P_rect_00: 7.215377e+02 0.000000e+00 6.095593e+02 0.000000e+00 0.000000e+00 "
        "7.215377e+02 1.728540e+02 0.000000e+00 0.000000e+00 0.000000e+00 1.000000e+00 "
        "0.000000e+00\n"
        "P_rect_02: 7.215377e+02 0.000000e+00 6.095593e+02 4.485728e+01 0.000000e+00 "
        "7.215377e+02 1.728540e+02 2.163791e-01 0.000000e+00 0.000000e+00 1.000000e+00 "
        "2.745884e-03\n"
        "P_rect_03: 7.215377e+02 0.000000e+00 6.095593e+02 -3.395242e+02 0.000000e+00 "
        "7.215377e+02 1.728540e+02 2.199936e+00 0.000000e+00 0.000000e+00 1.000000e+00 "
        "2.729905e-03\n")
    calibration = Calibration.read(path)
    assert calibration.rectified
    assert calibration.baseline == pytest.approx((44.85728 + 339.5242) / 721.5377)
    assert calibration.to_proto().left.fx == pytest.approx(721.5377)
    assert calibration.length_unit == "m" and calibration.image_size is None


@pytest.mark.parametrize("text, message", [
    ("hello\n", "neither"),
    ("cam0=[1 0 2; 0 1 3; 0 0 1]\nbaseline=10\n", "no cam1 entry"),
    ("P_rect_02: 1 2 3\nP_rect_03: 1 2 3\n", "P_rect_02: expected 12 finite values, got 3"),
    ("%YAML:1.0\nK1: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 1., 0. ]\n",
     "K1: expected 9 finite values, got 2"),
])
def test_malformed_files_are_value_errors_naming_the_entry(tmp_path, text, message):
    path = tmp_path / "calib.txt"
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        Calibration.read(path)


def _refusals():
    for line in (SHARED / "refusals.txt").read_text().splitlines():
        if line and not line.startswith("#"):
            name, entry = line.split("\t")
            yield name, entry


@pytest.mark.parametrize("name, entry", list(_refusals()))
def test_every_reader_refuses_the_shared_bad_files_naming_the_entry(name, entry):
    # The list the C++ reader's test reads too (tests/client/calibration_files_test.cc).
    with pytest.raises(ValueError) as error:
        Calibration.read(SHARED / name)
    assert entry in str(error.value) and str(SHARED / name) in str(error.value)


def test_distortion_model_and_image_size_are_read_and_sent():
    fisheye = Calibration.read(SHARED / "opencv_fisheye.yml")
    assert fisheye.distortion_model == "equidistant"
    assert fisheye.image_size == (320, 240) and fisheye.length_unit == "m"
    wire = fisheye.to_proto()
    assert wire.left.distortion_model == proto.DISTORTION_MODEL_EQUIDISTANT
    assert wire.right.distortion_model == proto.DISTORTION_MODEL_EQUIDISTANT
    assert list(wire.left.distortion) == [0.04, -0.012, 0.003, -0.0008]
    assert (wire.image_width, wire.image_height) == (320, 240)
    sized = Calibration.read(SHARED / "opencv_image_size.yml")
    assert sized.image_size == (320, 240) and sized.distortion_model == ""
    assert sized.to_proto().left.distortion_model == proto.DISTORTION_MODEL_UNSPECIFIED


def test_from_opencv_takes_any_layout():
    P1 = np.array([[500.0, 0, 320, 0], [0, 500, 240, 0], [0, 0, 1, 0]])
    calibration = Calibration.from_opencv(P1[:, :3], None, P1[:, :3], None, np.eye(3),
                                          np.array([[9, -0.1, 0, 0]])[0, 1:])
    assert calibration.to_proto().left.cx == 320 and calibration.t[0] == -0.1


def _same_cameras(got, want, tolerance):
    for a, b in ((got.k1, want.k1), (got.d1, want.d1), (got.k2, want.k2), (got.d2, want.d2),
                 (got.r, want.r), (got.t, want.t)):
        np.testing.assert_allclose(a, b, rtol=0, atol=tolerance)


def test_ros_camera_info_pair_gives_the_stereo_extrinsics():
    ros = Calibration.from_ros(SHARED / "ros_left.yaml", SHARED / "ros_right.yaml")
    expected = Calibration.read(SHARED / "ros_pair_expected.yml")
    _same_cameras(ros, expected, 1e-12)
    assert not ros.rectified and ros.distortion_model == "plumb_bob"
    assert ros.image_size == (640, 480) and ros.length_unit == "m"
    assert Calibration.read_pair(SHARED / "ros_left.yaml", SHARED / "ros_right.yaml").source \
        == f"{SHARED / 'ros_left.yaml'},{SHARED / 'ros_right.yaml'}"
    rectified = Calibration.read_pair(SHARED / "ros_rectified_left.yaml",
                                      SHARED / "ros_rectified_right.yaml")
    assert rectified.rectified and rectified.d1.size == 0
    assert rectified.t[0] == pytest.approx(-0.12, abs=1e-12)


def test_opencv_sample_two_files_are_merged():
    two = Calibration.read_pair(SHARED / "opencv_intrinsics.yml", SHARED / "opencv_extrinsics.yml")
    _same_cameras(two, Calibration.read(SHARED / "ros_pair_expected.yml"), 0)
    assert two.length_unit == ""


def _pair_refusals():
    for line in (SHARED / "pair_refusals.txt").read_text().splitlines():
        if line and not line.startswith("#"):
            yield tuple(line.split("\t"))


@pytest.mark.parametrize("first, second, entry", list(_pair_refusals()))
def test_every_reader_refuses_the_shared_bad_pairs_naming_the_entry(first, second, entry):
    with pytest.raises(ValueError) as error:
        Calibration.read_pair(SHARED / first, SHARED / second)
    assert entry in str(error.value)


def test_kitti_raw_cameras_are_built_beside_the_rectified_ones(tmp_path):
    path = tmp_path / "calib_cam_to_cam.txt"
    path.write_text(
        "S_02: 1.392000e+03 5.120000e+02\n"
        "K_02: 9.597910e+02 0 6.960217e+02 0 9.569251e+02 2.241806e+02 0 0 1\n"
        "D_02: -3.691481e-01 1.968681e-01 1.353473e-03 5.677587e-04 -6.770705e-02\n"
        "R_02: 9.999758e-01 -5.267463e-03 -4.552439e-03 5.251945e-03 9.999804e-01 "
        "-3.413835e-03 4.570332e-03 3.389843e-03 9.999838e-01\n"
        "T_02: 5.956621e-02 2.900141e-04 2.577209e-03\n"
        "S_rect_02: 1.242000e+03 3.750000e+02\n"
        "P_rect_02: 7.215377e+02 0 6.095593e+02 4.485728e+01 0 7.215377e+02 1.728540e+02 "
        "2.163791e-01 0 0 1 2.745884e-03\n"
        "S_03: 1.392000e+03 5.120000e+02\n"
        "K_03: 9.037596e+02 0 6.957519e+02 0 9.019653e+02 2.242509e+02 0 0 1\n"
        "D_03: -3.639558e-01 1.788651e-01 6.029694e-04 -3.922424e-04 -5.382460e-02\n"
        "R_03: 9.995599e-01 1.699522e-02 -2.431313e-02 -1.704422e-02 9.998531e-01 "
        "-1.809756e-03 2.427880e-02 2.223358e-03 9.997028e-01\n"
        "T_03: -4.731050e-01 5.551470e-03 -5.250882e-03\n"
        "P_rect_03: 7.215377e+02 0 6.095593e+02 -3.395242e+02 0 7.215377e+02 1.728540e+02 "
        "2.199936e+00 0 0 1 2.729905e-03\n")
    calibration = Calibration.read(path)
    raw = calibration.unrectified
    assert raw is not None and not raw.rectified and raw.image_size == (1392, 512)
    assert raw.t[0] == pytest.approx(-0.532, abs=0.002)
    assert calibration.for_images(1392, 512) is raw
    assert calibration.for_images(1242, 375) is calibration
    path.write_text("P_rect_02: 700 0 300 0 0 700 200 0 0 0 1 0\n"
                    "P_rect_03: 700 0 300 -300 0 700 200 0 0 0 1 0\nK_02: 1 0 0 0 1 0 0 0 1\n")
    with pytest.raises(ValueError, match="no D_02 entry"):
        Calibration.read(path)
