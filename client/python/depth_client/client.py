"""DepthClient: blocking calls to a remote DepthService (as client/depth_client.h).

Thread-safe: calls may run concurrently from several threads. Unary calls
block until the response arrives or their `timeout=` seconds pass (default:
the client's `deadline_s`); streams are bounded only by their own `timeout=`.
Calls that take numpy images take `color_order="rgb"` (default) or "bgr"
(cv2.imread's order). Failures raise DepthError with the grpc.StatusCode
(UNAVAILABLE when the server cannot be reached, DEADLINE_EXCEEDED, the
server's INVALID_ARGUMENT...); bad arguments raise ValueError before any call.
"""
from __future__ import annotations

import queue
import time
from collections import deque
from typing import Any, Deque, Iterable, Iterator, Optional, Tuple

import grpc

from depth_client._calls import Calls, StreamState, UnaryCall
from depth_client._proto.depth.v1 import depth_service_pb2 as pb
from depth_client.channel import ChannelSettings
from depth_client.errors import DepthError, from_rpc_error
from depth_client.messages import MonoResult, StereoResult, StreamStats
from depth_client.wire import ImageInput


_HALF_CLOSE = object()


class StereoStreamIterator:
    """Answers of a StreamStereo call, in frame order; `stats` holds the
    server's closing StreamStats once iteration ended.

    Frames are pulled from `pairs` on the caller's thread, only while fewer
    than `window` are unanswered: the client never reads ahead of its window.
    When the call ends because its server or the connection went away, the
    stream resumes on a new call (another replica under round robin),
    re-sending the frames not answered yet, within `reconnect_timeout`
    seconds; `reconnects` counts the resumes. close() (or leaving a `with`
    block) cancels the call.
    """

    def __init__(self, calls: Calls, state: StreamState,
                 pairs: Iterable[Tuple[ImageInput, ImageInput]]):
        self._calls = calls
        self._state = state
        # Each call reads its own queue, which _HALF_CLOSE ends.
        self._requests: "queue.Queue[Any]" = queue.Queue()
        self._ready: Deque[pb.StereoResponse] = deque()
        self._call = None
        self._exhausted = False
        self._done = False
        # Last: when `pairs` is not iterable, __del__ still finds a whole object.
        self._pairs = iter(pairs)

    @property
    def stats(self) -> Optional[StreamStats]:
        return self._state.stats

    @property
    def reconnects(self) -> int:
        return self._state.resume.reconnects

    def __iter__(self) -> "StereoStreamIterator":
        return self

    def __enter__(self) -> "StereoStreamIterator":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        self.close()

    @staticmethod
    def _outgoing(requests: "queue.Queue[Any]") -> Iterator[pb.StereoRequest]:
        while True:
            request = requests.get()
            if request is _HALF_CLOSE:
                return
            yield request

    def _open(self) -> None:
        self._call = self._calls.open_stream(self._outgoing(self._requests),
                                             timeout=self._state.timeout)

    def _fill(self) -> None:
        while not self._exhausted and self._state.has_room():
            try:
                pair = next(self._pairs)
            except StopIteration:
                self._exhausted = True
                self._requests.put(_HALF_CLOSE)
                break
            request = self._state.request(pair)
            if self._call is None:
                self._open()
            if request is not None:
                self._requests.put(request)
        if self._call is None:  # No frames at all: the server still closes with stats.
            self._open()

    def _resume(self, error: grpc.RpcError) -> None:
        """After the call failed: a new call with the unanswered frames, or
        the stream's DepthError."""
        self._requests.put(_HALF_CLOSE)  # ends the lost call's request thread
        verdict = self._state.lost(error, False, time.monotonic())
        if not verdict.resume:
            self.close()
            code = error.code() if callable(getattr(error, "code", None)) else None
            raise DepthError(code or grpc.StatusCode.UNKNOWN, verdict.details,
                             self._calls.target) from None
        time.sleep(verdict.wait)
        self._requests = queue.Queue()
        resumption = self._state.resume.resume()
        self._ready.extend(resumption.dropped)
        for request in resumption.resend:
            self._requests.put(request)
        if self._exhausted:
            self._requests.put(_HALF_CLOSE)
        self._open()

    def __next__(self) -> StereoResult:
        if self._done:
            raise StopIteration
        try:
            self._fill()
        except BaseException:
            self.close()
            raise
        while True:
            # A resume's drops come before the new call's answers.
            if self._ready:
                return self._state.dropped_result(self._ready.popleft())
            try:
                response = next(self._call)
            except StopIteration:
                self._done = True
                self._state.check_answered()
                raise
            except grpc.RpcError as e:
                self._resume(e)
                continue
            try:
                result = self._state.result(response)
            except DepthError:
                self.close()
                raise
            if result is not None:
                return result

    def close(self) -> None:
        """Cancels the call if it is still running; idempotent."""
        if self._call is not None and not self._done:
            self._call.cancel()
        self._done = True
        self._requests.put(_HALF_CLOSE)


class DepthClient:
    """Blocking client of one DepthService target; use as a context manager
    or call close(). `settings`: the other ChannelSettings fields (tls, ca,
    cert, key, server_name, token, deadline_s, reconnect_timeout_s, retries,
    max_message_mb, keepalive_ms), keyword only."""

    def __init__(self, target: str, **settings: Any):
        self._calls = Calls(ChannelSettings(target=target, **settings), grpc.secure_channel,
                            grpc.insecure_channel)

    @property
    def target(self) -> str:
        return self._calls.target

    def __enter__(self) -> "DepthClient":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self._calls.channel.close()

    def _run(self, call: UnaryCall) -> Any:
        try:
            response = call.start()
        except grpc.RpcError as e:
            raise from_rpc_error(e, self.target) from None
        return call.decode(response)

    def estimate_stereo(self, left: ImageInput, right: ImageInput, **options: Any) -> StereoResult:
        """One pair. `options`: color_order ('rgb' or 'bgr' numpy arrays),
        timeout (seconds), mono_left and mono_right (float32 HxW, both or
        none), calibration (a Calibration, a StereoCalibration or a file
        path), tag, and outputs (names of OUTPUTS), iterations, encoding,
        focal_baseline, min_confidence, latency_budget_ms, png16_scale,
        max_disparity, inference_scale, allow_downscale, vol_downsample (see
        StereoOptions in the proto)."""
        return self._run(self._calls.stereo(left, right, **options))

    def estimate_mono(self, image: ImageInput, **options: Any) -> MonoResult:
        """`options`: color_order, timeout, encoding, png16_scale, tag."""
        return self._run(self._calls.mono(image, **options))

    def stream_stereo(self, pairs: Iterable[Tuple[ImageInput, ImageInput]],
                      **options: Any) -> StereoStreamIterator:
        """Streams (left, right) pairs. `options`: policy ('all' or 'latest'),
        warm_start, warm_start_iterations, window (frames in flight) and
        estimate_stereo's but the mono maps (tag, color_order and calibration
        apply to every frame), reconnect_timeout (seconds a stream that lost
        its server keeps resuming; default the client's reconnect_timeout_s, 0
        = never). Not bounded by deadline_s; `timeout` bounds the whole
        stream."""
        options.setdefault("reconnect_timeout", self._calls.settings.reconnect_timeout_s)
        return StereoStreamIterator(self._calls, StreamState(self.target, **options), pairs)

    def health(self, service: str = "", *, timeout: Optional[float] = None) -> bool:
        """True when the grpc.health.v1 status of `service` ('' = the whole
        server) is SERVING."""
        return self.health_status(service, timeout=timeout) == "SERVING"

    def health_status(self, service: str = "", *, timeout: Optional[float] = None) -> str:
        """The serving status name (SERVING, NOT_SERVING, ...)."""
        return self._run(self._calls.health_status(service, timeout))

    def server_info(self, *, timeout: Optional[float] = None) -> pb.ServerInfo:
        return self._run(self._calls.server_info(timeout))
