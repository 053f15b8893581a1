"""depth_client.aio: the same calls with asyncio."""
import asyncio

import grpc
import numpy as np
import pytest

import depth_client.aio
from conftest import textured_pair
from depth_client import DepthClient, DepthError


def test_async_calls_match_the_blocking_client(server, small_pair):
    async def main():
        async with depth_client.aio.DepthClient(server.address) as client:
            healthy = await client.health()
            info = await client.server_info()
            results = await asyncio.gather(*(client.estimate_stereo(*small_pair, tag=str(i))
                                             for i in range(4)))
            with pytest.raises(DepthError) as error:
                await client.estimate_stereo(small_pair[0], small_pair[1][:, :10].copy())
            with pytest.raises(ValueError, match="encoding"):
                await client.estimate_stereo(*small_pair, encoding="bmp")
            return healthy, info, results, error.value
    healthy, info, results, error = asyncio.run(main())
    assert healthy and info.stereo_model.engine == "sgbm"
    assert [r.tag for r in results] == ["0", "1", "2", "3"]
    assert error.code == grpc.StatusCode.INVALID_ARGUMENT
    with DepthClient(server.address) as client:
        expected = client.estimate_stereo(*small_pair)
    for r in results:
        np.testing.assert_array_equal(r.disparity, expected.disparity)


@pytest.mark.parametrize("policy", ["all", "latest"])
def test_async_stream_from_an_async_iterable_stays_within_its_window(server, policy):
    taken = 0

    async def pairs():
        nonlocal taken
        for i in range(6):
            taken += 1
            yield textured_pair(seed=i)

    async def main():
        async with depth_client.aio.DepthClient(server.address) as client:
            stream = client.stream_stereo(pairs(), policy=policy, window=2)
            results = []
            async for result in stream:
                assert taken - len(results) <= 2
                results.append(result)
            return results, stream.stats
    results, stats = asyncio.run(main())
    assert [r.frame_index for r in results] == list(range(6))
    assert stats.frames == 6
    assert stats.dropped == sum(r.dropped for r in results)


def test_async_mono_call(mono_server, aloe):
    async def main():
        async with depth_client.aio.DepthClient(mono_server.address) as client:
            return await client.estimate_mono(aloe[0])
    result = asyncio.run(main())
    assert result.mono.ndim == 2 and result.mono.max() <= 1
