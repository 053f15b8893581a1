#!/usr/bin/python3
"""Per-call overhead of the Python client against depthctl (the C++ client).

Starts an SGBM depth_server on a free port, then sends one small pair
(--size, a random texture written as PNG files, sent ENCODED by both clients)
at concurrency 1: `depthctl bench --requests=N --concurrency=1` and the same
number of DepthClient.estimate_stereo calls. Prints key=value lines:
median ms per call of each client, the server's own total_ms, and the
difference. Run with the depth_client package importable (its test venv:
build/tests/python/python_client/venv/bin/python), e.g.

  V/bin/python bench/python_client_bench.py --server_bin=build/bin/depth_server \
      --depthctl=build/bin/depthctl
"""
import argparse
import re
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from bench_server import start_server
from depth_client import DepthClient


def write_pair(directory: Path, size: int):
    import cv2
    rng = np.random.default_rng(0)
    scene = rng.integers(0, 256, (size, size + 8, 3), dtype=np.uint8)
    paths = (directory / "left.png", directory / "right.png")
    cv2.imwrite(str(paths[0]), scene[:, :size])
    cv2.imwrite(str(paths[1]), scene[:, 8:])
    return [str(p) for p in paths]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--server_bin", default="build/bin/depth_server")
    parser.add_argument("--depthctl", default="build/bin/depthctl")
    parser.add_argument("--size", type=int, default=64, help="Pair width and height, pixels")
    parser.add_argument("--requests", type=int, default=300)
    args = parser.parse_args()

    process, address = start_server(args.server_bin)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            left, right = write_pair(Path(tmp), args.size)
            with DepthClient(address) as client:
                for _ in range(20):  # Warm-up: connection, SGBM matcher cache.
                    client.estimate_stereo(left, right)
                cpp = subprocess.run(
                    [args.depthctl, "bench", f"--server={address}", f"--left={left}",
                     f"--right={right}", f"--requests={args.requests}", "--concurrency=1"],
                    capture_output=True, text=True, check=True).stdout
                cpp_p50 = float(re.search(r"p50_ms=(\S+)", cpp).group(1))
                latencies, server_ms = [], []
                for _ in range(args.requests):
                    start = time.perf_counter()
                    result = client.estimate_stereo(left, right)
                    latencies.append((time.perf_counter() - start) * 1e3)
                    server_ms.append(result.timings["total_ms"])
    finally:
        process.terminate()
        process.wait(30)
    python_p50 = statistics.median(latencies)
    print(f"pair={args.size}x{args.size}")
    print(f"requests={args.requests}")
    print("concurrency=1")
    print(f"server_total_ms_p50={statistics.median(server_ms):.3f}")
    print(f"cpp_client_p50_ms={cpp_p50:.3f}")
    print(f"python_client_p50_ms={python_p50:.3f}")
    print(f"python_overhead_vs_cpp_ms={python_p50 - cpp_p50:.3f}")


if __name__ == "__main__":
    main()
