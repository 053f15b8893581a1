"""depth_client.aio.DepthClient: the blocking client's calls for asyncio.

Same arguments, results and errors as depth_client.DepthClient; use
`async with`, `await` the calls, and `async for` over stream_stereo, whose
`pairs` may be a sync or an async iterable.
"""
from __future__ import annotations

import asyncio
import time
from collections import deque
from typing import Any, AsyncIterable, Deque, Iterable, Optional, Union

import grpc
import grpc.aio

from depth_client._calls import Calls, StreamState, UnaryCall
from depth_client._proto.depth.v1 import depth_service_pb2 as pb
from depth_client.channel import ChannelSettings
from depth_client.errors import DepthError, from_rpc_error
from depth_client.messages import MonoResult, StereoResult, StreamStats
from depth_client.wire import ImageInput


_END = object()


class AsyncStereoStream:
    """Async iterator over a StreamStereo call's answers, in frame order;
    `stats` is set once iteration ended. Frames are pulled from `pairs` only
    while fewer than `window` are unanswered. A call lost with its server is
    resumed as the blocking client's (`reconnects` counts the resumes).
    aclose() cancels the call."""

    def __init__(self, calls: Calls, state: StreamState, pairs: Union[Iterable, AsyncIterable]):
        self._calls = calls
        self._state = state
        self._sync_pairs = None if hasattr(pairs, "__aiter__") else iter(pairs)
        self._async_pairs = pairs.__aiter__() if self._sync_pairs is None else None
        self._call = None
        self._ready: Deque[pb.StereoResponse] = deque()
        self._exhausted = False
        self._done = False

    @property
    def stats(self) -> Optional[StreamStats]:
        return self._state.stats

    @property
    def reconnects(self) -> int:
        return self._state.resume.reconnects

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
            self._call = self._calls.open_stream(timeout=self._state.timeout)

    async def _write(self, request: Optional[pb.StereoRequest]) -> None:
        """Writes `request` (None: half-closes); a call that has ended
        reports why at the next read, which resumes it."""
        try:
            if request is None:
                await self._call.done_writing()
            else:
                await self._call.write(request)
        except (grpc.RpcError, asyncio.InvalidStateError):
            pass

    async def _fill(self) -> None:
        while not self._exhausted and self._state.has_room():
            pair = await self._next_pair()
            if pair is _END:
                self._exhausted = True
                self._open()  # No frames at all: the server still closes with stats.
                await self._write(None)
                break
            request = self._state.request(pair)
            self._open()
            if request is not None:
                await self._write(request)

    async def _resume(self, error: grpc.RpcError) -> None:
        verdict = self._state.lost(error, False, time.monotonic())
        if not verdict.resume:
            code = error.code() if callable(getattr(error, "code", None)) else None
            raise DepthError(code or grpc.StatusCode.UNKNOWN, verdict.details,
                             self._calls.target)
        await asyncio.sleep(verdict.wait)
        self._call = None
        self._open()
        resumption = self._state.resume.resume()
        self._ready.extend(resumption.dropped)
        for request in resumption.resend:
            await self._write(request)
        if self._exhausted:
            await self._write(None)

    async def __anext__(self) -> StereoResult:
        if self._done:
            raise StopAsyncIteration
        try:
            await self._fill()
            while True:
                if self._ready:  # a resume's drops come before the new call's answers
                    return self._state.dropped_result(self._ready.popleft())
                try:
                    response = await self._call.read()
                except grpc.RpcError as e:
                    await self._resume(e)
                    continue
                if response is grpc.aio.EOF:
                    self._done = True
                    self._state.check_answered()
                    raise StopAsyncIteration
                result = self._state.result(response)
                if result is not None:
                    return result
        except StopAsyncIteration:
            raise
        except BaseException:
            await self.aclose()
            raise

    async def aclose(self) -> None:
        if self._call is not None and not self._done:
            self._call.cancel()
        self._done = True


class DepthClient:
    """asyncio client of one DepthService target; `async with` or aclose().
    `settings` as depth_client.DepthClient's."""

    def __init__(self, target: str, **settings: Any):
        self._calls = Calls(ChannelSettings(target=target, **settings), grpc.aio.secure_channel,
                            grpc.aio.insecure_channel)

    @property
    def target(self) -> str:
        return self._calls.target

    async def __aenter__(self) -> "DepthClient":
        return self

    async def __aexit__(self, *exc) -> None:
        await self.aclose()

    async def aclose(self) -> None:
        await self._calls.channel.close()

    async def _run(self, call: UnaryCall) -> Any:
        try:
            response = await call.start()
        except grpc.RpcError as e:
            raise from_rpc_error(e, self.target) from None
        return call.decode(response)

    async def estimate_stereo(self, left: ImageInput, right: ImageInput,
                              **options: Any) -> StereoResult:
        return await self._run(self._calls.stereo(left, right, **options))

    async def estimate_mono(self, image: ImageInput, **options: Any) -> MonoResult:
        return await self._run(self._calls.mono(image, **options))

    def stream_stereo(self, pairs: Union[Iterable, AsyncIterable],
                      **options: Any) -> AsyncStereoStream:
        options.setdefault("reconnect_timeout", self._calls.settings.reconnect_timeout_s)
        return AsyncStereoStream(self._calls, StreamState(self.target, **options), pairs)

    async def health(self, service: str = "", *, timeout: Optional[float] = None) -> bool:
        return await self.health_status(service, timeout=timeout) == "SERVING"

    async def health_status(self, service: str = "", *, timeout: Optional[float] = None) -> str:
        return await self._run(self._calls.health_status(service, timeout))

    async def server_info(self, *, timeout: Optional[float] = None) -> pb.ServerInfo:
        return await self._run(self._calls.server_info(timeout))
