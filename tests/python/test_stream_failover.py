"""Streams that lose their replica: two depth_server processes, round robin
over both, and the replica serving the stream killed (-9) or drained
(SIGTERM) after 8 answers. Every frame is answered once, in order, with the
outputs of a stream without a failure (SGBM is deterministic)."""
import asyncio
import re
import signal
import time
import urllib.request

import numpy as np
import pytest

from conftest import textured_pair
from depth_client import DepthClient, DepthError
from depth_client import aio

FRAMES = 40
BEFORE_FAILURE = 8


def open_streams(server) -> float:
    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{server.metrics_port}/metrics",
                                    timeout=5) as r:
            text = r.read().decode()
    except OSError:
        return -1
    match = re.search(r"^depth_inflight_streams (\S+)$", text, re.M)
    return float(match.group(1)) if match else -1


def serving(replicas):
    """The replica with the stream open (waits for it)."""
    end = time.monotonic() + 30
    while time.monotonic() < end:
        for replica in replicas:
            if open_streams(replica) == 1:
                return replica
        time.sleep(0.005)
    raise AssertionError("no replica has the stream open")


@pytest.fixture
def replicas(start_server):
    return [start_server("--drain_timeout_s=30") for _ in range(2)]


@pytest.fixture(scope="module")
def pairs():
    return [textured_pair(240, 320, shift=8, seed=100 + i) for i in range(FRAMES)]


def target(replicas):
    return "ipv4:" + ",".join(r.address for r in replicas)


def reference(replicas, pairs):
    with DepthClient(replicas[0].address) as client:
        return [r.disparity for r in client.stream_stereo(pairs, tag="ref")]


def check(results, expected, stream, replica):
    assert [r.frame_index for r in results] == list(range(FRAMES))
    assert not any(r.dropped for r in results)
    for got, want in zip(results, expected):
        np.testing.assert_array_equal(got.disparity, want)
    assert stream.reconnects == 1
    assert stream.stats.frames == FRAMES


@pytest.mark.parametrize("signal_number", [signal.SIGKILL, signal.SIGTERM])
def test_blocking_stream_survives_the_serving_replica(replicas, pairs, signal_number):
    expected = reference(replicas, pairs)
    results = []
    with DepthClient(target(replicas)) as client:
        stream = client.stream_stereo(pairs)
        for result in stream:
            results.append(result)
            if len(results) == BEFORE_FAILURE:
                lost = serving(replicas)
                lost.process.send_signal(signal_number)
    check(results, expected, stream, lost)
    if signal_number == signal.SIGTERM:
        assert lost.process.wait(60) == 0


@pytest.mark.parametrize("signal_number", [signal.SIGKILL, signal.SIGTERM])
def test_asyncio_stream_survives_the_serving_replica(replicas, pairs, signal_number):
    expected = reference(replicas, pairs)

    async def main():
        results = []
        async with aio.DepthClient(target(replicas)) as client:
            stream = client.stream_stereo(pairs)
            async for result in stream:
                results.append(result)
                if len(results) == BEFORE_FAILURE:
                    serving(replicas).process.send_signal(signal_number)
        return results, stream

    results, stream = asyncio.run(main())
    check(results, expected, stream, None)


def test_a_stream_whose_only_replica_stays_gone_fails_after_the_give_up_time(replicas, pairs):
    with DepthClient(replicas[1].address, reconnect_timeout_s=1.0) as client:
        stream = client.stream_stereo(pairs)
        next(stream)
        replicas[1].kill()
        start = time.monotonic()
        with pytest.raises(DepthError) as error:
            for _ in stream:
                pass
    assert error.value.code.name == "UNAVAILABLE"
    assert "gave up resuming the stream after" in error.value.details
    assert 1.0 <= time.monotonic() - start < 20
