"""python3 -m depth_client writes what depthctl writes and prints what it prints."""
import os
import re
import sys

import cv2
import numpy as np
import pytest

from conftest import run
from depth_client import cli


def python_cli(*args):
    return run([sys.executable, "-m", "depth_client", *args])


def test_connection_and_encoding_defaults_are_depthctls(depthctl):
    # Each CLI takes them from its library's options (ClientOptions,
    # ChannelSettings), which must agree.
    help_text = run([depthctl, "stereo", "--help"]).stdout
    cpp = dict(re.findall(r'--(\w+)  .*\(default: "([^"]*)"\)', help_text))
    args = cli._parser().parse_args(["stereo", "--server=x", "--left=l", "--right=r",
                                     "--out_dir=o"])
    for flag in ("deadline_ms", "retries", "keepalive_ms", "max_message_mb", "encoding"):
        assert str(getattr(args, flag)) == cpp[flag], flag


def test_stereo_writes_depthctls_files(server, depthctl, aloe, tmp_path):
    common = [f"--server={server.address}", f"--left={aloe[0]}", f"--right={aloe[1]}",
              "--focal_baseline=100", "--encoding=float16"]
    cpp = run([depthctl, "stereo", *common, f"--out_dir={tmp_path / 'cpp'}"])
    py = python_cli("stereo", *common, f"--out_dir={tmp_path / 'py'}")
    assert cpp.returncode == 0 and py.returncode == 0, cpp.stderr + py.stderr
    files = sorted(os.listdir(tmp_path / "cpp"))
    assert sorted(os.listdir(tmp_path / "py")) == files
    assert {"disparity.pfm", "confidence.pfm", "depth.pfm", "disparity.png",
            "disparity_color.png"} <= set(files)
    for name in files:
        cpp_file, py_file = tmp_path / "cpp" / name, tmp_path / "py" / name
        if name.endswith(".pfm"):
            assert py_file.read_bytes() == cpp_file.read_bytes(), name
        else:
            a = cv2.imread(str(cpp_file), cv2.IMREAD_UNCHANGED)
            b = cv2.imread(str(py_file), cv2.IMREAD_UNCHANGED)
            assert a.dtype == b.dtype and a.shape == b.shape, name
            # Previews: the same TURBO colours, up to a rounding tie.
            assert np.abs(a.astype(int) - b.astype(int)).max() <= (0 if a.dtype == np.uint16 else 8)
    # The summary line, without the server's timings.
    strip = lambda text: [f for f in text.split() if not f.split("=")[0].endswith("_ms")]
    assert strip(py.stdout) == strip(cpp.stdout)


def test_stereo_ground_truth_line_matches_depthctl(server, depthctl, aloe, tmp_path):
    gt = "/usr/share/doc/opencv-doc/examples/data/aloeGT.png"
    if not os.path.isfile(gt):
        pytest.skip("opencv-doc's aloeGT.png is not installed")
    common = [f"--server={server.address}", f"--left={aloe[0]}", f"--right={aloe[1]}",
              f"--gt={gt}", "--gt_scale=1"]
    cpp = run([depthctl, "stereo", *common, f"--out_dir={tmp_path / 'cpp'}"])
    py = python_cli("stereo", *common, f"--out_dir={tmp_path / 'py'}")
    assert cpp.returncode == 0 and py.returncode == 0, cpp.stderr + py.stderr
    assert py.stdout.splitlines()[-1] == cpp.stdout.splitlines()[-1]


def test_mono_writes_depthctls_files(mono_server, depthctl, aloe, tmp_path):
    common = [f"--server={mono_server.address}", f"--image={aloe[0]}"]
    cpp = run([depthctl, "mono", *common, f"--out_dir={tmp_path / 'cpp'}"])
    py = python_cli("mono", *common, f"--out_dir={tmp_path / 'py'}")
    assert cpp.returncode == 0 and py.returncode == 0, cpp.stderr + py.stderr
    assert (tmp_path / "py" / "mono.pfm").read_bytes() == \
        (tmp_path / "cpp" / "mono.pfm").read_bytes()
    a = cv2.imread(str(tmp_path / "cpp" / "mono_color.png"))
    b = cv2.imread(str(tmp_path / "py" / "mono_color.png"))
    assert np.abs(a.astype(int) - b.astype(int)).max() <= 8
    assert py.stdout.split()[:2] == cpp.stdout.split()[:2]


def test_health_and_info_print_what_depthctl_prints(server, depthctl):
    for command in ("health", "info"):
        cpp = run([depthctl, command, f"--server={server.address}"])
        py = python_cli(command, f"--server={server.address}")
        assert (py.returncode, py.stdout) == (cpp.returncode, cpp.stdout) == (0, cpp.stdout)


def test_failures_and_usage_errors_exit_like_depthctl(tmp_path):
    unreachable = python_cli("health", "--server=127.0.0.1:1", "--retries=1")
    assert unreachable.returncode == 1 and "UNAVAILABLE" in unreachable.stderr
    missing = python_cli("stereo", "--server=127.0.0.1:1", "--left=/nonexistent.png",
                         "--right=/nonexistent.png", f"--out_dir={tmp_path}")
    assert missing.returncode == 1 and "/nonexistent.png" in missing.stderr
    assert python_cli("stereo", "--server=x:1").returncode == 2
    assert python_cli("info", "--server=x:1", "--left=a.png").returncode == 2
    assert python_cli("health", "--help").returncode == 0


def test_bad_calib_file_is_named_like_depthctl(depthctl, aloe, tmp_path):
    calib = tmp_path / "calib.txt"
    calib.write_text("cam0=[20 0 24; 0 20 16; 0 0 1]\ncam1=[20 0 26; 0 20 16; 0 0 1]\n")
    common = ["--server=127.0.0.1:1", "--retries=1", f"--left={aloe[0]}", f"--right={aloe[1]}",
              f"--out_dir={tmp_path / 'out'}", f"--calib={calib}"]
    cpp = run([depthctl, "stereo", *common])
    py = python_cli("stereo", *common)
    assert cpp.returncode == py.returncode == 1, cpp.stderr + py.stderr
    for result in (cpp, py):
        assert str(calib) in result.stderr and "baseline" in result.stderr, result.stderr


def _compare_output_folders(cpp_dir, py_dir):
    files = sorted(os.listdir(cpp_dir))
    assert sorted(os.listdir(py_dir)) == files
    for name in files:
        if name.endswith((".pfm", ".ply")) or name == "depth_mm.png":
            assert (py_dir / name).read_bytes() == (cpp_dir / name).read_bytes(), name
    return files


# Needs the server's calibrated path (issue 16): depth and points from a
# rectified Middlebury calib.txt.
def test_stereo_with_middlebury_calib_writes_depthctls_files_needs_server_calibration(
        server, depthctl, aloe, tmp_path):
    calib = tmp_path / "calib.txt"
    calib.write_text("cam0=[3740 0 641; 0 3740 555; 0 0 1]\ncam1=[3740 0 651; 0 3740 555; 0 0 1]\n"
                     "doffs=10\nbaseline=160\nwidth=1282\nheight=1110\n")
    common = [f"--server={server.address}", f"--left={aloe[0]}", f"--right={aloe[1]}",
              f"--calib={calib}"]
    cpp = run([depthctl, "stereo", *common, f"--out_dir={tmp_path / 'cpp'}"])
    py = python_cli("stereo", *common, f"--out_dir={tmp_path / 'py'}")
    assert cpp.returncode == 0 and py.returncode == 0, cpp.stderr + py.stderr
    files = _compare_output_folders(tmp_path / "cpp", tmp_path / "py")
    assert {"depth.pfm", "depth_mm.png", "points.ply"} <= set(files)
    assert py.stdout.splitlines()[-1] == cpp.stdout.splitlines()[-1]
    assert cpp.stdout.splitlines()[-1].startswith("points=")


# Needs the server's calibrated path (issue 16): a raw pair, rectified by the
# server; both CLIs colour the points through the returned rectification.
def test_stereo_with_raw_calib_colours_points_like_depthctl_needs_server_calibration(
        server, depthctl, tmp_path):
    data = "/usr/share/doc/opencv-doc/examples/data"
    if not os.path.isfile(f"{data}/left01.jpg"):
        pytest.skip("opencv-doc's chessboard pairs are not installed")
    calib = tmp_path / "calib.yml"
    made = run([depthctl, "calibrate", f"--left_glob={data}/left*[0-9].jpg",
                f"--right_glob={data}/right*[0-9].jpg", f"--out={calib}"])
    assert made.returncode == 0, made.stderr
    common = [f"--server={server.address}", f"--left={data}/left01.jpg",
              f"--right={data}/right01.jpg", f"--calib={calib}"]
    cpp = run([depthctl, "stereo", *common, f"--out_dir={tmp_path / 'cpp'}"])
    py = python_cli("stereo", *common, f"--out_dir={tmp_path / 'py'}")
    assert cpp.returncode == 0 and py.returncode == 0, cpp.stderr + py.stderr
    files = _compare_output_folders(tmp_path / "cpp", tmp_path / "py")
    assert {"points.ply", "depth_mm.png"} <= set(files)
