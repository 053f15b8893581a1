"""python3 -m depth_client writes what depthctl writes and prints what it prints."""
import os
import sys

import cv2
import numpy as np
import pytest

from conftest import run


def python_cli(*args):
    return run([sys.executable, "-m", "depth_client", *args])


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
