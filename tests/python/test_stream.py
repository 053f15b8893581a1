"""StreamStereo through stream_stereo: order, window, policies, stats."""
import grpc
import numpy as np
import pytest

from conftest import textured_pair
from depth_client import DepthClient, DepthError


class CountingPairs:
    """An iterable of pairs that records how many were taken."""

    def __init__(self, count, **pair_options):
        self.pairs = [textured_pair(seed=i, **pair_options) for i in range(count)]
        self.taken = 0

    def __iter__(self):
        for pair in self.pairs:
            self.taken += 1
            yield pair


@pytest.mark.parametrize("window", [1, 3])
def test_all_policy_answers_every_frame_in_order_within_the_window(server, window):
    pairs = CountingPairs(8)
    with DepthClient(server.address) as client:
        stream = client.stream_stereo(pairs, window=window, tag="s")
        results = []
        for result in stream:
            # Never more than `window` frames taken beyond those answered.
            assert pairs.taken - len(results) <= window
            results.append(result)
    assert [r.frame_index for r in results] == list(range(8))
    assert all(not r.dropped and r.tag == "s" and r.disparity.shape == (48, 64)
               for r in results)
    assert stream.stats.frames == 8 and stream.stats.dropped == 0
    assert "total_ms" in stream.stats.mean_timings
    with DepthClient(server.address) as client:
        single = client.estimate_stereo(*pairs.pairs[5])
    np.testing.assert_array_equal(results[5].disparity, single.disparity)


def test_latest_policy_answers_every_frame_dropped_ones_without_maps(server):
    pairs = CountingPairs(16, height=240, width=320)
    with DepthClient(server.address) as client:
        stream = client.stream_stereo(pairs, policy="latest", window=4,
                                      outputs=["disparity"])
        results = list(stream)
    assert [r.frame_index for r in results] == list(range(16))
    dropped = [r for r in results if r.dropped]
    assert all(r.disparity is None for r in dropped)
    assert all(r.disparity is not None for r in results if not r.dropped)
    assert not results[-1].dropped  # The newest frame is always processed.
    assert stream.stats.frames == 16 and stream.stats.dropped == len(dropped)


def test_empty_stream_closes_with_stats(server):
    with DepthClient(server.address) as client:
        stream = client.stream_stereo([])
        assert list(stream) == []
    assert stream.stats is not None and stream.stats.frames == 0


def test_bad_stream_arguments_are_value_errors_before_any_call(small_pair):
    with DepthClient("127.0.0.1:1", retries=1) as client:
        with pytest.raises(ValueError, match="policy"):
            client.stream_stereo([small_pair], policy="newest")
        with pytest.raises(ValueError, match="window"):
            client.stream_stereo([small_pair], window=0)
        with pytest.raises(ValueError, match="pairs"):
            next(client.stream_stereo([small_pair[0]]))
        with pytest.raises(ValueError, match="left"):
            next(client.stream_stereo([(np.zeros((4, 4), np.float64), small_pair[1])]))


def test_server_errors_end_the_stream_with_their_code(server, small_pair):
    left, right = small_pair
    with DepthClient(server.address) as client:
        stream = client.stream_stereo([(left, right), (left, right[:, :32].copy())], window=1)
        assert next(stream).frame_index == 0
        with pytest.raises(DepthError) as error:
            next(stream)
    assert error.value.code == grpc.StatusCode.INVALID_ARGUMENT


def test_closing_a_stream_early_cancels_it(server):
    pairs = CountingPairs(50)
    with DepthClient(server.address) as client:
        with client.stream_stereo(pairs, window=2) as stream:
            next(stream)
        assert pairs.taken <= 3
        assert list(stream) == []
        assert client.health()


def test_pairs_that_are_not_iterable_raise_without_a_del_warning():
    import gc
    import sys
    seen = []
    previous = sys.unraisablehook
    sys.unraisablehook = seen.append
    try:
        with DepthClient("127.0.0.1:1") as client:
            with pytest.raises(TypeError):
                client.stream_stereo(42)
        gc.collect()
    finally:
        sys.unraisablehook = previous
    assert seen == []


def test_a_streams_timeout_bounds_the_whole_stream(server):
    pairs = [textured_pair(seed=i) for i in range(3)]
    with DepthClient(server.address) as client:
        with pytest.raises(DepthError) as error:
            list(client.stream_stereo(pairs, timeout=1e-6))
    assert error.value.code == grpc.StatusCode.DEADLINE_EXCEEDED
