"""Fixtures of the Python client's tests: real depth_server processes on free ports.

ctest (tests/python/CMakeLists.txt) passes the binaries and folders through
the environment: DEPTH_SERVER, DEPTHCTL, DEPTH_SOURCE_DIR, DEPTH_SHARED_DIR.
"""
from __future__ import annotations

import os
import re
import signal
import subprocess
import threading
import time
import urllib.request
from pathlib import Path
from typing import List

import numpy as np
import pytest

SOURCE_DIR = Path(os.environ.get("DEPTH_SOURCE_DIR", Path(__file__).resolve().parents[2]))
TLS_DIR = SOURCE_DIR / "tests" / "client" / "testdata" / "tls"
OPENCV_DATA = Path("/usr/share/doc/opencv-doc/examples/data")
TLS_SERVER_NAME = "depth-server.test"
TOKEN = "secret-token"


def _binary(variable: str) -> str:
    path = os.environ.get(variable, "")
    if not path or not os.access(path, os.X_OK):
        pytest.skip(f"{variable} is not set to a built binary (run through ctest)")
    return path


class Server:
    """A depth_server process; `address` is 127.0.0.1:<port it picked>."""

    def __init__(self, binary: str, args: List[str]):
        self.process = subprocess.Popen(
            [binary, "--host=127.0.0.1", "--port=0", "--metrics_port=-1",
             "--stereo_engine=sgbm", "--drain_timeout_s=1", "--lame_duck_ms=0", *args],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.output: List[str] = []
        ready = threading.Event()
        self.port = self.metrics_port = 0

        def pump() -> None:
            for line in self.process.stdout:
                self.output.append(line)
                match = re.search(r"listening on port (\d+) \(metrics port (-?\d+)\)", line)
                if match:
                    self.port, self.metrics_port = int(match.group(1)), int(match.group(2))
                    ready.set()
            ready.set()

        threading.Thread(target=pump, daemon=True).start()
        if not ready.wait(120) or not self.port:
            self.kill()
            raise RuntimeError("depth_server did not start:\n" + "".join(self.output))
        self.address = f"127.0.0.1:{self.port}"

    def requests_served(self) -> float:
        """Sum of depth_requests_total over methods and codes (from /metrics)."""
        with urllib.request.urlopen(f"http://127.0.0.1:{self.metrics_port}/metrics",
                                    timeout=10) as r:
            text = r.read().decode()
        return sum(float(m) for m in
                   re.findall(r"^depth_requests_total\{[^}]*\} (\S+)$", text, re.M))

    def kill(self) -> None:
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGKILL)
        self.process.wait(30)

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
            try:
                self.process.wait(30)
            except subprocess.TimeoutExpired:
                self.kill()


@pytest.fixture(scope="session")
def server_binary() -> str:
    return _binary("DEPTH_SERVER")


@pytest.fixture(scope="session")
def depthctl() -> str:
    return _binary("DEPTHCTL")


@pytest.fixture
def start_server(server_binary):
    """start_server(*flags) -> Server, stopped after the test."""
    started: List[Server] = []

    def start(*args: str) -> Server:
        server = Server(server_binary, list(args))
        started.append(server)
        return server
    yield start
    for server in started:
        server.stop()


@pytest.fixture(scope="session")
def server(server_binary):
    """One plain SGBM server shared by the tests that only make calls."""
    s = Server(server_binary, [])
    yield s
    s.stop()


@pytest.fixture(scope="session")
def tiny_vfm() -> str:
    shared = Path(os.environ.get("DEPTH_SHARED_DIR", SOURCE_DIR.parent / "shared"))
    path = shared / "fixtures" / "stereoanywhere" / "tiny_vfm.torchscript.pt"
    if not path.is_file():
        pytest.skip(f"{path} is absent (a fresh clone without shared/)")
    return str(path)


@pytest.fixture(scope="session")
def mono_server(server_binary, tiny_vfm):
    """SGBM stereo plus a tiny TorchScript VFM, for mono calls and mono maps."""
    s = Server(server_binary, [f"--vfm_torchscript={tiny_vfm}"])
    yield s
    s.stop()


@pytest.fixture(scope="session")
def aloe() -> tuple:
    left, right = OPENCV_DATA / "aloeL.jpg", OPENCV_DATA / "aloeR.jpg"
    if not left.is_file() or not right.is_file():
        pytest.skip("opencv-doc's Aloe pair is not installed")
    return str(left), str(right)


def textured_pair(height: int = 48, width: int = 64, shift: int = 4, seed: int = 0):
    """A random-texture RGB pair whose right view sees the scene `shift`
    pixels to the left of the left view's (disparity `shift`)."""
    rng = np.random.default_rng(seed)
    scene = rng.integers(0, 256, (height, width + shift, 3), dtype=np.uint8)
    scene = np.repeat(np.repeat(scene[::2, ::2], 2, axis=0), 2, axis=1)[:height, :width + shift]
    left = np.ascontiguousarray(scene[:, :width])
    right = np.ascontiguousarray(scene[:, shift:])
    return left, right


@pytest.fixture
def small_pair():
    return textured_pair()


def png_bytes(rgb: np.ndarray) -> bytes:
    import cv2
    image = rgb[:, :, ::-1] if rgb.ndim == 3 else rgb  # OpenCV writes BGR.
    ok, data = cv2.imencode(".png", np.ascontiguousarray(image))
    assert ok
    return data.tobytes()


def run(args: List[str], timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run(args, capture_output=True, text=True, timeout=timeout)


def tokens_file(directory: Path) -> str:
    path = directory / "tokens.txt"
    path.write_text(f"# test tokens\n{TOKEN}\n")
    return str(path)


def tls_file(name: str) -> str:
    return str(TLS_DIR / name)

