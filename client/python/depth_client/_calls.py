"""What the blocking and the asyncio clients share: the channel and its stubs,
each call's request and the decoding of its answer, and a stream's
bookkeeping. The clients add only the waiting (blocking or awaited)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Optional

import grpc

from depth_client._proto.depth.v1 import depth_service_pb2 as pb
from depth_client._proto.depth.v1 import depth_service_pb2_grpc as pb_grpc
from depth_client._proto.grpc.health.v1 import health_pb2, health_pb2_grpc
from depth_client._resume import StreamResume, Verdict
from depth_client.channel import ChannelSettings, channel_args
from depth_client.errors import DepthError
from depth_client.messages import (StereoResult, StreamStats, decode_mono_response,
                                   decode_stereo_response, mono_request, stereo_options,
                                   stereo_request, stream_stats_of)
from depth_client.wire import DEFAULT_COLOR_ORDER, ImageInput, check_color_order


@dataclass(frozen=True)
class UnaryCall:
    """A stub method with its request and call settings, and what turns the
    response into the call's result."""

    method: Callable[..., Any]
    request: Any
    timeout: Optional[float]
    metadata: Any
    decode: Callable[[Any], Any]

    def start(self) -> Any:
        """The blocking stub's response, or the asyncio stub's awaitable call;
        grpc.RpcError on failure."""
        return self.method(self.request, timeout=self.timeout, metadata=self.metadata)


def _serving_status_name(response: health_pb2.HealthCheckResponse) -> str:
    return health_pb2.HealthCheckResponse.ServingStatus.Name(response.status)


def _unchanged(response: Any) -> Any:
    return response


class Calls:
    """The channel to one target (made by `grpc` or `grpc.aio`'s channel
    functions), its stubs, and the calls on them."""

    def __init__(self, settings: ChannelSettings, secure_channel: Callable[..., Any],
                 insecure_channel: Callable[..., Any]):
        self.settings = settings
        target, credentials, options = channel_args(settings)
        self.channel = (secure_channel(target, credentials, options) if credentials
                        else insecure_channel(target, options))
        self.stub = pb_grpc.DepthServiceStub(self.channel)
        self._health = health_pb2_grpc.HealthStub(self.channel)

    @property
    def target(self) -> str:
        return self.settings.target

    def _unary(self, method: Callable[..., Any], request: Any, decode: Callable[[Any], Any],
               timeout: Optional[float]) -> UnaryCall:
        """`timeout`: seconds for this call; None = the client's deadline_s."""
        chosen = self.settings.timeout if timeout is None else check_timeout(timeout)
        return UnaryCall(method, request, chosen, self.settings.metadata(), decode)

    def stereo(self, left: ImageInput, right: ImageInput, *, mono_left=None, mono_right=None,
               calibration=None, tag: str = "", color_order: str = DEFAULT_COLOR_ORDER,
               timeout: Optional[float] = None, model: str = "", **options: Any) -> UnaryCall:
        """`options`: stereo_options' keywords; `model`: the server's model
        repository model to answer ("" = its default)."""
        request = stereo_request(left, right, options=stereo_options(**options),
                                 mono_left=mono_left, mono_right=mono_right,
                                 calibration=calibration, tag=tag, color_order=color_order,
                                 model=model)
        return self._unary(self.stub.EstimateStereo, request, decode_stereo_response, timeout)

    def mono(self, image: ImageInput, *, timeout: Optional[float] = None,
             **options: Any) -> UnaryCall:
        """`options`: mono_request's keywords."""
        return self._unary(self.stub.EstimateMono, mono_request(image, **options),
                           decode_mono_response, timeout)

    def health_status(self, service: str, timeout: Optional[float] = None) -> UnaryCall:
        return self._unary(self._health.Check, health_pb2.HealthCheckRequest(service=service),
                           _serving_status_name, timeout)

    def server_info(self, timeout: Optional[float] = None) -> UnaryCall:
        return self._unary(self.stub.GetServerInfo, pb.ServerInfoRequest(), _unchanged, timeout)

    def open_stream(self, *request_iterator: Any, timeout: Optional[float] = None) -> Any:
        """A StreamStereo call, bounded by `timeout` seconds for the whole
        stream when given (not by deadline_s); the blocking stub takes the
        iterator of its requests, the asyncio one is written to."""
        return self.stub.StreamStereo(*request_iterator, timeout=timeout,
                                      metadata=self.settings.metadata())


def check_timeout(timeout: Any) -> float:
    if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) \
            or not timeout > 0 or timeout != timeout or timeout == float("inf"):
        raise ValueError(f"timeout: must be a finite number of seconds > 0, got {timeout!r}")
    return float(timeout)


def check_window(window: Any) -> int:
    if isinstance(window, bool) or not isinstance(window, int) or window < 1:
        raise ValueError(f"window: must be an integer >= 1, got {window!r}")
    return window


class StreamState:
    """A stream's frames turned into requests and its answers into results:
    options and calibration go in the first message of each call only, as the
    server applies them to the whole call; `resume` (_resume.py) keeps what a
    lost call had not answered. `options`: stereo_options' keywords."""

    def __init__(self, target: str, *, policy: str = "all", window: int = 4,
                 calibration=None, tag: str = "", color_order: str = DEFAULT_COLOR_ORDER,
                 timeout: Optional[float] = None, reconnect_timeout: float = 30.0,
                 model: str = "", **options: Any):
        self.target = target
        # Every frame names it: the server answers each with its serving version.
        self.model = model
        self.window = check_window(window)
        self.tag = tag
        self.calibration = calibration
        self.color_order = check_color_order(color_order)
        # The whole stream's bound in seconds; None = unbounded.
        self.timeout = None if timeout is None else check_timeout(timeout)
        self.options = stereo_options(policy=policy, **options)
        self.resume = StreamResume(reconnect_timeout)
        self.frames_sent = 0
        self.in_flight = 0
        self.stats: Optional[StreamStats] = None

    def has_room(self) -> bool:
        return self.in_flight < self.window

    def request(self, pair: Any) -> Optional[pb.StereoRequest]:
        """The next frame, counted as in flight: its request to write on the
        current call, or None while the stream is between calls."""
        if not isinstance(pair, (tuple, list)) or len(pair) != 2:
            raise ValueError(f"pairs[{self.frames_sent}]: expected a (left, right) pair")
        first = self.frames_sent == 0
        request = stereo_request(pair[0], pair[1], options=self.options if first else None,
                                 calibration=self.calibration if first else None, tag=self.tag,
                                 color_order=self.color_order, model=self.model)
        self.frames_sent += 1
        self.in_flight += 1
        return self.resume.sent(request)

    def result(self, response: pb.StereoResponse) -> Optional[StereoResult]:
        """The answer to the oldest frame in flight, or None for the closing
        statistics (then in `stats`)."""
        if response.HasField("stream_stats"):
            self.stats = stream_stats_of(self.resume.stream_stats(response.stream_stats))
            return None
        try:
            response = self.resume.answered(response)
        except ValueError as e:
            raise DepthError(grpc.StatusCode.INTERNAL, str(e), self.target) from None
        self.in_flight -= 1
        return decode_stereo_response(response)

    def dropped_result(self, response: pb.StereoResponse) -> StereoResult:
        """One of Resumption.dropped, answered to the caller."""
        self.in_flight -= 1
        return decode_stereo_response(response)

    def lost(self, error: grpc.RpcError, cancelled_by_caller: bool, now: float) -> Verdict:
        code = error.code() if callable(getattr(error, "code", None)) else grpc.StatusCode.UNKNOWN
        details = error.details() if callable(getattr(error, "details", None)) else str(error)
        return self.resume.lost(code or grpc.StatusCode.UNKNOWN, details or "",
                                cancelled_by_caller, now)

    def check_answered(self) -> None:
        """Once the server closed the stream: DepthError(DATA_LOSS) unless
        every frame was answered."""
        if self.in_flight:
            raise DepthError(grpc.StatusCode.DATA_LOSS,
                             f"the stream ended with {self.in_flight} frames unanswered",
                             self.target)
