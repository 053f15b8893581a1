"""depth_client.aio.DepthClient: the blocking client's calls for asyncio.

Same arguments, results and errors as depth_client.DepthClient; use
`async with`, `await` the calls, and `async for` over stream_stereo, whose
`pairs` may be a sync or an async iterable.
"""
from __future__ import annotations

from typing import Any, AsyncIterable, Iterable, Optional, Union

import grpc
import grpc.aio

from depth_client._proto.depth.v1 import depth_service_pb2 as pb
from depth_client._proto.depth.v1 import depth_service_pb2_grpc as pb_grpc
from depth_client._proto.grpc.health.v1 import health_pb2, health_pb2_grpc
from depth_client.channel import ChannelSettings, channel_args
from depth_client.client import StreamPlan
from depth_client.errors import DepthError, from_rpc_error
from depth_client.messages import (MonoResult, StereoResult, StreamStats, decode_mono_response,
                                   decode_stereo_response, mono_request, stereo_options,
                                   stereo_request, stream_stats_of)
from depth_client.wire import ImageInput


_END = object()


class AsyncStereoStream:
    """Async iterator over a StreamStereo call's answers, in frame order;
    `stats` is set once iteration ended. Frames are pulled from `pairs` only
    while fewer than `window` are unanswered. aclose() cancels the call."""

    def __init__(self, client: "DepthClient", plan: StreamPlan,
                 pairs: Union[Iterable, AsyncIterable]):
        self._client = client
        self._plan = plan
        self._sync_pairs = None if hasattr(pairs, "__aiter__") else iter(pairs)
        self._async_pairs = pairs.__aiter__() if self._sync_pairs is None else None
        self._call = None
        self._in_flight = 0
        self._exhausted = False
        self._done = False
        self.stats: Optional[StreamStats] = None

    def __aiter__(self) -> "AsyncStereoStream":
        return self

    async def __aenter__(self) -> "AsyncStereoStream":
        return self

    async def __aexit__(self, *exc) -> None:
        await self.aclose()

    async def _next_pair(self):
        """The next pair, or _END (coroutines cannot raise StopIteration)."""
        if self._sync_pairs is not None:
            return next(self._sync_pairs, _END)
        try:
            return await self._async_pairs.__anext__()
        except StopAsyncIteration:
            return _END

    def _open(self) -> None:
        if self._call is None:
            self._call = self._client._stub.StreamStereo(metadata=self._client._settings.metadata())

    async def _fill(self) -> None:
        while not self._exhausted and self._in_flight < self._plan.window:
            pair = await self._next_pair()
            if pair is _END:
                self._exhausted = True
                self._open()  # No frames at all: the server still closes with stats.
                await self._call.done_writing()
                break
            request = self._plan.request(pair)
            self._open()
            await self._call.write(request)
            self._in_flight += 1

    async def __anext__(self) -> StereoResult:
        if self._done:
            raise StopAsyncIteration
        try:
            await self._fill()
            while True:
                response = await self._call.read()
                if response is grpc.aio.EOF:
                    self._done = True
                    if self._in_flight:
                        raise DepthError(grpc.StatusCode.DATA_LOSS, f"the stream ended with "
                                         f"{self._in_flight} frames unanswered",
                                         self._client.target)
                    raise StopAsyncIteration
                if response.HasField("stream_stats"):
                    self.stats = stream_stats_of(response.stream_stats)
                    continue
                self._in_flight -= 1
                return decode_stereo_response(response)
        except grpc.RpcError as e:
            await self.aclose()
            raise from_rpc_error(e, self._client.target) from None
        except (StopAsyncIteration, DepthError):
            raise
        except BaseException:
            await self.aclose()
            raise

    async def aclose(self) -> None:
        if self._call is not None and not self._done:
            self._call.cancel()
        self._done = True


class DepthClient:
    """asyncio client of one DepthService target; `async with` or aclose()."""

    def __init__(self, target: str, *, tls: bool = False, ca: Optional[str] = None,
                 cert: Optional[str] = None, key: Optional[str] = None,
                 token: Optional[str] = None, deadline_s: Optional[float] = 30.0,
                 retries: int = 3, max_message_mb: int = 64,
                 server_name: Optional[str] = None, keepalive_ms: int = 0):
        self._settings = ChannelSettings(target=target, tls=tls, ca=ca, cert=cert, key=key,
                                         server_name=server_name, token=token,
                                         deadline_s=deadline_s, retries=retries,
                                         max_message_mb=max_message_mb,
                                         keepalive_ms=keepalive_ms)
        target, credentials, options = channel_args(self._settings)
        self._channel = (grpc.aio.secure_channel(target, credentials, options) if credentials
                         else grpc.aio.insecure_channel(target, options))
        self._stub = pb_grpc.DepthServiceStub(self._channel)
        self._health = health_pb2_grpc.HealthStub(self._channel)

    @property
    def target(self) -> str:
        return self._settings.target

    async def __aenter__(self) -> "DepthClient":
        return self

    async def __aexit__(self, *exc) -> None:
        await self.aclose()

    async def aclose(self) -> None:
        await self._channel.close()

    async def _unary(self, method, request):
        try:
            return await method(request, timeout=self._settings.timeout,
                                metadata=self._settings.metadata())
        except grpc.RpcError as e:
            raise from_rpc_error(e, self.target) from None

    async def estimate_stereo(self, left: ImageInput, right: ImageInput, *, outputs=None,
                              iterations: int = 0, encoding: str = "float32", mono_left=None,
                              mono_right=None, calibration=None, focal_baseline: float = 0,
                              min_confidence: float = 0, latency_budget_ms: int = 0,
                              tag: str = "", **extra) -> StereoResult:
        options = stereo_options(outputs=outputs, iterations=iterations, encoding=encoding,
                                 focal_baseline=focal_baseline, min_confidence=min_confidence,
                                 latency_budget_ms=latency_budget_ms, **extra)
        request = stereo_request(left, right, options=options, mono_left=mono_left,
                                 mono_right=mono_right, calibration=calibration, tag=tag)
        return decode_stereo_response(await self._unary(self._stub.EstimateStereo, request))

    async def estimate_mono(self, image: ImageInput, *, encoding: str = "float32",
                            png16_scale: float = 0, tag: str = "") -> MonoResult:
        request = mono_request(image, encoding=encoding, png16_scale=png16_scale, tag=tag)
        return decode_mono_response(await self._unary(self._stub.EstimateMono, request))

    def stream_stereo(self, pairs: Union[Iterable, AsyncIterable], *, policy: str = "all",
                      warm_start: bool = False, warm_start_iterations: int = 0,
                      window: int = 4, **options: Any) -> AsyncStereoStream:
        plan = StreamPlan(policy, warm_start, warm_start_iterations, window, options)
        return AsyncStereoStream(self, plan, pairs)

    async def health(self, service: str = "") -> bool:
        return await self.health_status(service) == "SERVING"

    async def health_status(self, service: str = "") -> str:
        response = await self._unary(self._health.Check,
                                     health_pb2.HealthCheckRequest(service=service))
        return health_pb2.HealthCheckResponse.ServingStatus.Name(response.status)

    async def server_info(self) -> pb.ServerInfo:
        return await self._unary(self._stub.GetServerInfo, pb.ServerInfoRequest())
