#!/usr/bin/python3
"""Fair shares and priorities between callers of one server (README "Flows,
classes and limits"), measured with real clients.

Starts an SGBM depth_server with one stereo worker on a free port and sends
the Middlebury Aloe pair (opencv-doc, 640x554, as JPEG bytes decoded by the
server; --shrink divides its sides):
  1. a stream paced at 2 frames/s, alone, then beside a client keeping 8 unary
     calls in flight (each client names itself with client_id): the stream's
     median and p90 per-frame latency, and the flood's throughput alone and
     beside the stream (work conservation);
  2. a 4-way NORMAL flood beside a 4-way BACKGROUND flood of another client:
     NORMAL's share of the completions (BACKGROUND's counted from its calls
     sent within the window), then BACKGROUND's throughput once the
     NORMAL flood is gone against its throughput alone;
  3. one HIGH call arriving behind 8 queued NORMAL calls: its latency against
     the time of one call alone.
Prints key=value lines. Run with the depth_client package importable (its
test venv: build/tests/python/python_client/venv/bin/python), e.g.

  V/bin/python bench/fleet_scheduling_bench.py --server_bin=build/bin/depth_server

tests/python/test_scheduling.py runs the same scenarios with shorter windows
and asserts the ratios with a margin.
"""
import argparse
import statistics
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Sequence, Tuple

from bench_server import start_server
from depth_client import DepthClient

ALOE = Path("/usr/share/doc/opencv-doc/examples/data")


def aloe_pair(shrink: int = 1) -> Tuple[bytes, bytes]:
    """The Aloe pair as JPEG bytes, each side divided by `shrink`."""
    import cv2
    pair = []
    for name in ("aloeL.jpg", "aloeR.jpg"):
        image = cv2.imread(str(ALOE / name))
        if shrink > 1:
            image = cv2.resize(image, (image.shape[1] // shrink, image.shape[0] // shrink),
                               interpolation=cv2.INTER_AREA)
        ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, 95])
        assert ok
        pair.append(data.tobytes())
    return pair[0], pair[1]


class Flood:
    """`concurrency` threads of one client each keeping one call in flight
    until stopped; records each completion's time."""

    def __init__(self, address: str, pair: Sequence[str], concurrency: int, client_id: str,
                 priority: str = "normal"):
        self._client = DepthClient(address, client_id=client_id, deadline_s=120)
        self._pair, self._priority = pair, priority
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self.calls: List[Tuple[float, float]] = []  # (sent, answered) of each success
        self.errors: List[str] = []
        self._threads = [threading.Thread(target=self._run, daemon=True)
                         for _ in range(concurrency)]

    def _run(self) -> None:
        while not self._stop.is_set():
            sent = time.monotonic()
            try:
                self._client.estimate_stereo(*self._pair, priority=self._priority)
            except Exception as e:  # counted and reported, never silent
                with self._lock:
                    self.errors.append(str(e))
                continue
            with self._lock:
                self.calls.append((sent, time.monotonic()))

    def start(self) -> "Flood":
        for t in self._threads:
            t.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(120)
        self._client.close()

    def completed_between(self, start: float, end: float) -> int:
        """Calls answered in [start, end)."""
        with self._lock:
            return sum(start <= answered < end for _, answered in self.calls)

    def sent_and_completed_between(self, start: float, end: float) -> int:
        """Calls both sent and answered in [start, end): none of them was
        already running at `start`."""
        with self._lock:
            return sum(start <= sent and answered < end for sent, answered in self.calls)


def paced_stream(address: str, pair: Sequence[str], frames: int, fps: float) -> List[float]:
    """Per-frame latencies in ms of a stream sending one frame every 1/fps s
    (window 1: each frame is sent after the previous answer, at its tick)."""
    sent: List[float] = []
    period = 1.0 / fps

    def pairs():
        start = time.monotonic()
        for i in range(frames):
            time.sleep(max(0.0, start + i * period - time.monotonic()))
            sent.append(time.monotonic())
            yield pair

    latencies = []
    with DepthClient(address, client_id="robot-stream") as client:
        for i, _ in enumerate(client.stream_stereo(pairs(), window=1)):
            latencies.append((time.monotonic() - sent[i]) * 1e3)
    return latencies


def p90(values: Sequence[float]) -> float:
    return statistics.quantiles(values, n=10)[-1]


@dataclass
class Windows:
    frames: int = 20          # stream frames per measurement
    share_s: float = 8.0      # NORMAL vs BACKGROUND window
    alone_s: float = 4.0      # throughput windows
    shrink: int = 1           # the Aloe pair's sides divided by this


def stream_beside_flood(address: str, pair, w: Windows) -> Dict[str, float]:
    alone = paced_stream(address, pair, w.frames, fps=2)
    flood = Flood(address, pair, 8, "batch-job").start()
    time.sleep(1.0)  # the flood's backlog builds up
    t0 = time.monotonic()
    beside = paced_stream(address, pair, w.frames, fps=2)
    t1 = time.monotonic()
    time.sleep(w.alone_s)
    t2 = time.monotonic()
    flood.stop()
    return {
        "stream_alone_median_ms": statistics.median(alone),
        "stream_alone_p90_ms": p90(alone),
        "stream_beside_flood_median_ms": statistics.median(beside),
        "stream_beside_flood_p90_ms": p90(beside),
        "stream_slowdown_median": statistics.median(beside) / statistics.median(alone),
        "flood_beside_stream_per_s": flood.completed_between(t0, t1) / (t1 - t0),
        "flood_alone_per_s": flood.completed_between(t1, t2) / (t2 - t1),
        "flood_errors": len(flood.errors),
    }


def normal_beside_background(address: str, pair, w: Windows) -> Dict[str, float]:
    background = Flood(address, pair, 4, "mapper", priority="background").start()
    time.sleep(w.alone_s)
    t0 = time.monotonic()
    time.sleep(w.alone_s)
    t1 = time.monotonic()
    normal = Flood(address, pair, 4, "robots", priority="normal").start()
    time.sleep(1.0)
    t2 = time.monotonic()
    time.sleep(w.share_s)
    t3 = time.monotonic()
    normal.stop()
    time.sleep(1.0)
    t4 = time.monotonic()
    time.sleep(w.alone_s)
    t5 = time.monotonic()
    background.stop()
    # A BACKGROUND call already computing when NORMAL's flood came finishes
    # first whatever the policy: count the calls sent within the window.
    n = normal.completed_between(t2, t3)
    b = background.sent_and_completed_between(t2, t3)
    return {
        "normal_completions": n,
        "background_completions": b,
        "normal_share": n / max(1, n + b),
        "background_alone_per_s": background.completed_between(t0, t1) / (t1 - t0),
        "background_after_normal_per_s": background.completed_between(t4, t5) / (t5 - t4),
        "share_errors": len(normal.errors) + len(background.errors),
    }


def high_behind_normal(address: str, pair) -> Dict[str, float]:
    with DepthClient(address, client_id="operator") as client:
        start = time.monotonic()
        client.estimate_stereo(*pair, priority="high")
        alone_ms = (time.monotonic() - start) * 1e3
        flood = Flood(address, pair, 8, "batch-job").start()
        time.sleep(1.0)
        start = time.monotonic()
        client.estimate_stereo(*pair, priority="high")
        behind_ms = (time.monotonic() - start) * 1e3
        flood.stop()
    return {"high_alone_ms": alone_ms, "high_behind_8_normal_ms": behind_ms,
            "high_slowdown": behind_ms / alone_ms}


def run_all(server_bin: str, w: Windows) -> Dict[str, float]:
    pair = aloe_pair(w.shrink)
    process, address = start_server(server_bin, "--stereo_workers=1")
    try:
        with DepthClient(address) as client:
            for _ in range(5):  # connection, SGBM matcher cache
                client.estimate_stereo(*pair)
        figures = {}
        figures.update(stream_beside_flood(address, pair, w))
        figures.update(normal_beside_background(address, pair, w))
        figures.update(high_behind_normal(address, pair))
        return figures
    finally:
        process.terminate()
        process.wait(30)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--server_bin", default="build/bin/depth_server")
    parser.add_argument("--frames", type=int, default=Windows.frames)
    parser.add_argument("--shrink", type=int, default=1, help="Divide the pair's sides by this")
    args = parser.parse_args()
    if not (ALOE / "aloeL.jpg").exists():
        sys.exit(f"needs the Aloe pair of opencv-doc in {ALOE}")
    print(f"pair=aloe/{args.shrink} jpeg, engine=sgbm, stereo_workers=1")
    for key, value in run_all(args.server_bin,
                              Windows(frames=args.frames, shrink=args.shrink)).items():
        print(f"{key}={value:.3f}" if isinstance(value, float) else f"{key}={value}")


if __name__ == "__main__":
    main()
