"""DepthClient: blocking calls to a remote DepthService (as client/depth_client.h).

Thread-safe: calls may run concurrently from several threads. Unary calls
block until the response arrives or `deadline_s` passes; streams are not
bounded by it. Failures raise DepthError with the grpc.StatusCode
(UNAVAILABLE when the server cannot be reached, DEADLINE_EXCEEDED, the
server's INVALID_ARGUMENT...); bad arguments raise ValueError before any call.
"""
from __future__ import annotations

import queue
from typing import Any, Iterable, Iterator, Optional, Tuple

import grpc

from depth_client._proto.depth.v1 import depth_service_pb2 as pb
from depth_client._proto.depth.v1 import depth_service_pb2_grpc as pb_grpc
from depth_client._proto.grpc.health.v1 import health_pb2, health_pb2_grpc
from depth_client.channel import ChannelSettings, channel_args
from depth_client.errors import DepthError, from_rpc_error
from depth_client.messages import (MonoResult, StereoResult, StreamStats, decode_mono_response,
                                   decode_stereo_response, mono_request, stereo_options,
                                   stereo_request, stream_stats_of)
from depth_client.wire import ImageInput


def check_window(window: Any) -> int:
    if isinstance(window, bool) or not isinstance(window, int) or window < 1:
        raise ValueError(f"window: must be an integer >= 1, got {window!r}")
    return window


class StreamPlan:
    """A stream's settings and its frames turned into requests, one at a time:
    options and calibration in the first message only, as the server applies
    them to the whole stream."""

    def __init__(self, policy: str, warm_start: bool, warm_start_iterations: int, window: int,
                 options: dict):
        self.window = check_window(window)
        self.tag = options.pop("tag", "")
        self.calibration = options.pop("calibration", None)
        self.options = stereo_options(policy=policy, warm_start=warm_start,
                                      warm_start_iterations=warm_start_iterations, **options)
        self.frames_sent = 0

    def request(self, pair) -> pb.StereoRequest:
        if not isinstance(pair, (tuple, list)) or len(pair) != 2:
            raise ValueError(f"pairs[{self.frames_sent}]: expected a (left, right) pair")
        first = self.frames_sent == 0
        request = stereo_request(pair[0], pair[1], options=self.options if first else None,
                                 calibration=self.calibration if first else None, tag=self.tag)
        self.frames_sent += 1
        return request


_HALF_CLOSE = object()


class StereoStreamIterator:
    """Answers of a StreamStereo call, in frame order; `stats` holds the
    server's closing StreamStats once iteration ended.

    Frames are pulled from `pairs` on the caller's thread, only while fewer
    than `window` are unanswered: the client never reads ahead of its window.
    close() (or leaving a `with` block) cancels the call.
    """

    def __init__(self, client: "DepthClient", plan: StreamPlan,
                 pairs: Iterable[Tuple[ImageInput, ImageInput]]):
        self._client = client
        self._plan = plan
        self._pairs = iter(pairs)
        self._requests: "queue.Queue[Any]" = queue.Queue()
        self._call = None
        self._in_flight = 0
        self._exhausted = False
        self._done = False
        self.stats: Optional[StreamStats] = None

    def __iter__(self) -> "StereoStreamIterator":
        return self

    def __enter__(self) -> "StereoStreamIterator":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        self.close()

    def _outgoing(self) -> Iterator[pb.StereoRequest]:
        while True:
            request = self._requests.get()
            if request is _HALF_CLOSE:
                return
            yield request

    def _fill(self) -> None:
        while not self._exhausted and self._in_flight < self._plan.window:
            try:
                pair = next(self._pairs)
            except StopIteration:
                self._exhausted = True
                self._requests.put(_HALF_CLOSE)
                break
            request = self._plan.request(pair)
            if self._call is None:
                self._call = self._client._stub.StreamStereo(
                    self._outgoing(), metadata=self._client._settings.metadata())
            self._requests.put(request)
            self._in_flight += 1
        if self._call is None:  # No frames at all: the server still closes with stats.
            self._call = self._client._stub.StreamStereo(
                self._outgoing(), metadata=self._client._settings.metadata())

    def _read(self) -> Optional[pb.StereoResponse]:
        try:
            return next(self._call)
        except StopIteration:
            return None
        except grpc.RpcError as e:
            self.close()
            raise from_rpc_error(e, self._client.target) from None

    def __next__(self) -> StereoResult:
        if self._done:
            raise StopIteration
        try:
            self._fill()
        except BaseException:
            self.close()
            raise
        while True:
            response = self._read()
            if response is None:
                self._done = True
                if self._in_flight:
                    raise DepthError(grpc.StatusCode.DATA_LOSS,
                                     f"the stream ended with {self._in_flight} frames unanswered",
                                     self._client.target)
                raise StopIteration
            if response.HasField("stream_stats"):
                self.stats = stream_stats_of(response.stream_stats)
                continue
            self._in_flight -= 1
            return decode_stereo_response(response)

    def close(self) -> None:
        """Cancels the call if it is still running; idempotent."""
        if self._call is not None and not self._done:
            self._call.cancel()
        self._done = True
        self._requests.put(_HALF_CLOSE)


class DepthClient:
    """Blocking client of one DepthService target; use as a context manager
    or call close()."""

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
        self._channel = (grpc.secure_channel(target, credentials, options) if credentials
                         else grpc.insecure_channel(target, options))
        self._stub = pb_grpc.DepthServiceStub(self._channel)
        self._health = health_pb2_grpc.HealthStub(self._channel)

    @property
    def target(self) -> str:
        return self._settings.target

    def __enter__(self) -> "DepthClient":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self._channel.close()

    def _unary(self, method, request):
        try:
            return method(request, timeout=self._settings.timeout,
                          metadata=self._settings.metadata())
        except grpc.RpcError as e:
            raise from_rpc_error(e, self.target) from None

    def estimate_stereo(self, left: ImageInput, right: ImageInput, *, outputs=None,
                        iterations: int = 0, encoding: str = "float32", mono_left=None,
                        mono_right=None, calibration=None, focal_baseline: float = 0,
                        min_confidence: float = 0, latency_budget_ms: int = 0, tag: str = "",
                        **extra) -> StereoResult:
        """One pair. `extra`: png16_scale, max_disparity, inference_scale,
        allow_downscale, vol_downsample (see StereoOptions in the proto)."""
        options = stereo_options(outputs=outputs, iterations=iterations, encoding=encoding,
                                 focal_baseline=focal_baseline, min_confidence=min_confidence,
                                 latency_budget_ms=latency_budget_ms, **extra)
        request = stereo_request(left, right, options=options, mono_left=mono_left,
                                 mono_right=mono_right, calibration=calibration, tag=tag)
        return decode_stereo_response(self._unary(self._stub.EstimateStereo, request))

    def estimate_mono(self, image: ImageInput, *, encoding: str = "float32",
                      png16_scale: float = 0, tag: str = "") -> MonoResult:
        request = mono_request(image, encoding=encoding, png16_scale=png16_scale, tag=tag)
        return decode_mono_response(self._unary(self._stub.EstimateMono, request))

    def stream_stereo(self, pairs: Iterable[Tuple[ImageInput, ImageInput]], *,
                      policy: str = "all", warm_start: bool = False,
                      warm_start_iterations: int = 0, window: int = 4,
                      **options) -> StereoStreamIterator:
        """Streams (left, right) pairs; `options` as estimate_stereo's (tag and
        calibration apply to every frame). Not bounded by deadline_s."""
        plan = StreamPlan(policy, warm_start, warm_start_iterations, window, options)
        return StereoStreamIterator(self, plan, pairs)

    def health(self, service: str = "") -> bool:
        """True when the grpc.health.v1 status of `service` ('' = the whole
        server) is SERVING."""
        return self.health_status(service) == "SERVING"

    def health_status(self, service: str = "") -> str:
        """The serving status name (SERVING, NOT_SERVING, ...)."""
        response = self._unary(self._health.Check, health_pb2.HealthCheckRequest(service=service))
        return health_pb2.HealthCheckResponse.ServingStatus.Name(response.status)

    def server_info(self) -> pb.ServerInfo:
        return self._unary(self._stub.GetServerInfo, pb.ServerInfoRequest())
