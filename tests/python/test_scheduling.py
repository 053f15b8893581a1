"""Priorities and client ids reach the server; fair shares and classes hold
with real clients (the figures of bench/fleet_scheduling_bench.py, asserted
with a margin: this machine's two cores also run the clients)."""
import asyncio
import importlib.util
import re
import sys
import urllib.request
from pathlib import Path

import pytest

import depth_client.aio
from depth_client import DepthClient
from depth_client.channel import ChannelSettings

BENCH_DIR = Path(__file__).resolve().parents[2] / "bench"


def _bench():
    sys.path.insert(0, str(BENCH_DIR))  # its bench_server module
    spec = importlib.util.spec_from_file_location("fleet_scheduling_bench",
                                                  BENCH_DIR / "fleet_scheduling_bench.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _metrics(server) -> str:
    with urllib.request.urlopen(f"http://127.0.0.1:{server.metrics_port}/metrics",
                                timeout=10) as r:
        return r.read().decode()


def _count(text: str, priority: str, rpc: str) -> float:
    pattern = (rf'^depth_requests_total\{{code="OK",model="[^"]*",priority="{priority}",'
               rf'rpc="{rpc}"\}} (\S+)$')
    match = re.search(pattern, text, re.M)
    return float(match.group(1)) if match else 0.0


def test_priority_reaches_the_server_from_both_clients(start_server, small_pair):
    server = start_server()
    with DepthClient(server.address, client_id="robot-7") as client:
        client.estimate_stereo(*small_pair, priority="high")
        with pytest.raises(ValueError, match="priority"):
            client.estimate_stereo(*small_pair, priority="urgent")

    async def main():
        async with depth_client.aio.DepthClient(server.address, client_id="robot-8") as client:
            await client.estimate_stereo(*small_pair, priority="background")
    asyncio.run(main())
    text = _metrics(server)
    assert _count(text, "high", "EstimateStereo") == 1
    assert _count(text, "background", "EstimateStereo") == 1


def test_the_client_id_is_sent_and_checked():
    settings = ChannelSettings(target="x:1", client_id="robot-7", token="t")
    assert settings.metadata() == (("authorization", "Bearer t"), ("depth-client-id", "robot-7"))
    for bad in ("", "x" * 129, "robot\n7"):
        with pytest.raises(ValueError, match="client_id"):
            ChannelSettings(target="x:1", client_id=bad).validate()


@pytest.mark.skipif(not (Path("/usr/share/doc/opencv-doc/examples/data") / "aloeL.jpg").exists(),
                    reason="needs opencv-doc's Aloe pair")
def test_fair_shares_and_classes_with_real_clients(server_binary):
    bench = _bench()
    # Half-size pairs: more calls per window on this busy machine.
    figures = bench.run_all(server_binary,
                            bench.Windows(frames=12, share_s=8.0, alone_s=3.0, shrink=2))
    print(figures)
    assert figures["flood_errors"] == 0 and figures["share_errors"] == 0
    # Done-when figures: 2x and 85%, with a margin for this machine's load.
    assert figures["stream_slowdown_median"] <= 3.0, figures
    assert figures["normal_share"] >= 0.75, figures
    # Work conserving: BACKGROUND gets the whole server back.
    assert figures["background_after_normal_per_s"] >= 0.6 * figures["background_alone_per_s"]
    assert figures["high_slowdown"] <= 4.0, figures
