"""A stream's resume bookkeeping (as client/stream_resume.h): when its call
ends because the server or the connection went away, the stream opens a new
call and re-sends what the lost one had not answered. Free of gRPC and of
time: the caller passes `now` and does the waiting, so the tests need neither
a server nor sleeps.

Frames are numbered in send order for the whole stream; each call's server
numbers its own from 0 and answered() maps them back. ALL re-sends every
unanswered frame; LATEST re-sends the newest and answers the others as
dropped. Each frame is answered once and an answered frame is never re-sent.
A call's first message carries the stream's calibration and options (the
server takes them from it), so a resumed call starts as the first did, with a
cold warm start. Resuming gives up `reconnect_timeout` seconds after the loss
(an answer on a resumed call ends the outage), with exponential backoff and
jitter between tries; errors the request caused are never resumed.
"""
from __future__ import annotations

import random
from collections import deque
from dataclasses import dataclass, field
from typing import Callable, Deque, List, Optional, Tuple

import grpc

from depth_client._proto.depth.v1 import depth_service_pb2 as pb

# As the channel's retry policy (channel.py).
INITIAL_BACKOFF_S = 0.1
MAX_BACKOFF_S = 2.0
BACKOFF_MULTIPLIER = 2.0
JITTER = 0.2


def is_server_loss(code: grpc.StatusCode, details: str, cancelled_by_caller: bool) -> bool:
    """UNAVAILABLE, a CANCELLED the caller did not ask for (a server shutting
    down), or the transport resetting the call's stream."""
    if code == grpc.StatusCode.UNAVAILABLE:
        return True
    if code == grpc.StatusCode.CANCELLED:
        return not cancelled_by_caller
    if code in (grpc.StatusCode.INTERNAL, grpc.StatusCode.UNKNOWN):
        return "RST_STREAM" in details or "Stream removed" in details
    return False


@dataclass
class Verdict:
    resume: bool
    wait: float = 0.0
    # The stream's error when not resuming.
    details: str = ""


@dataclass
class Resumption:
    resend: List[pb.StereoRequest] = field(default_factory=list)
    dropped: List[pb.StereoResponse] = field(default_factory=list)


class StreamResume:
    def __init__(self, reconnect_timeout: float = 30.0, *,
                 initial_backoff: float = INITIAL_BACKOFF_S, max_backoff: float = MAX_BACKOFF_S,
                 multiplier: float = BACKOFF_MULTIPLIER, jitter: float = JITTER,
                 random_unit: Callable[[], float] = random.random):
        if not reconnect_timeout >= 0:
            raise ValueError(f"reconnect_timeout: must be >= 0, got {reconnect_timeout!r}")
        self._timeout = float(reconnect_timeout)
        self._initial = initial_backoff
        self._max = max_backoff
        self._multiplier = multiplier
        self._jitter = jitter
        self._random = random_unit
        self._options: Optional[pb.StereoOptions] = None
        self._calibration: Optional[pb.StereoCalibration] = None
        self._frames_sent = 0
        self._frames_dropped = 0
        # (index, request, written on some call already), oldest first.
        self._unanswered: Deque[Tuple[int, pb.StereoRequest, bool]] = deque()
        self._call_open = True
        self._call_sent = 0
        self._call_answered = 0
        self._outage_start: Optional[float] = None
        self._backoff = initial_backoff
        self.reconnects = 0
        self.frames_resent = 0

    @property
    def unanswered(self) -> int:
        return len(self._unanswered)

    def _first_of_call(self, request: pb.StereoRequest) -> pb.StereoRequest:
        first = pb.StereoRequest()
        first.CopyFrom(request)
        if self._calibration is not None and not first.HasField("calibration"):
            first.calibration.CopyFrom(self._calibration)
        if self._options is not None:
            if not first.HasField("options"):
                first.options.CopyFrom(self._options)
            else:  # the server takes these from a call's first message
                first.options.frame_policy = self._options.frame_policy
                first.options.warm_start = self._options.warm_start
                first.options.warm_start_iterations = self._options.warm_start_iterations
                first.options.priority = self._options.priority
        return first

    def sent(self, request: pb.StereoRequest) -> Optional[pb.StereoRequest]:
        """The message to write on the current call, or None while there is
        none (the frame goes with the next resume())."""
        if self._frames_sent == 0:
            if request.HasField("options"):
                self._options = request.options
            if request.HasField("calibration"):
                self._calibration = request.calibration
        self._unanswered.append((self._frames_sent, request, self._call_open))
        self._frames_sent += 1
        if not self._call_open:
            return None
        self._call_sent += 1
        return self._first_of_call(request) if self._call_sent == 1 else request

    def answered(self, response: pb.StereoResponse) -> pb.StereoResponse:
        """The current call's next answer, renumbered as the caller's frame.
        ValueError when the server answers out of order or beyond what it was
        sent."""
        if (response.frame_index != self._call_answered or self._call_answered >= self._call_sent
                or not self._unanswered):
            raise ValueError(f"the server answered frame {response.frame_index} of its call, "
                             f"expected frame {self._call_answered} of the {self._call_sent} "
                             "it was sent")
        self._call_answered += 1
        index, _, _ = self._unanswered.popleft()
        response.frame_index = index
        if response.dropped:
            self._frames_dropped += 1
        self._outage_start = None
        self._backoff = self._initial
        return response

    def lost(self, code: grpc.StatusCode, details: str, cancelled_by_caller: bool,
             now: float) -> Verdict:
        """The current call ended with `code` at `now` (seconds, monotonic)."""
        self._call_open = False
        if self._timeout == 0 or not is_server_loss(code, details, cancelled_by_caller):
            return Verdict(False, 0.0, details)
        if self._outage_start is None:
            self._outage_start = now
        give_up = self._outage_start + self._timeout
        if now >= give_up:
            return Verdict(False, 0.0,
                           f"gave up resuming the stream after {now - self._outage_start:.3g}s "
                           f"({self.reconnects} resumes): {details}")
        factor = 1 + self._jitter * (2 * self._random() - 1)
        wait = min(self._backoff * factor, give_up - now)
        self._backoff = min(self._backoff * self._multiplier, self._max)
        return Verdict(True, wait, details)

    def resume(self) -> Resumption:
        """A new call is open: what to write on it in order, and the answers
        the caller gets first (LATEST drops)."""
        resumption = Resumption()
        latest = self._options is not None and \
            self._options.frame_policy == pb.FRAME_POLICY_LATEST
        while latest and len(self._unanswered) > 1:
            index, request, _ = self._unanswered.popleft()
            resumption.dropped.append(
                pb.StereoResponse(tag=request.tag, frame_index=index, dropped=True))
            self._frames_dropped += 1
        frames = list(self._unanswered)
        self._unanswered.clear()
        for index, request, written in frames:
            resumption.resend.append(self._first_of_call(request) if not resumption.resend
                                     else request)
            self.frames_resent += written
            self._unanswered.append((index, request, True))
        self._call_open = True
        self._call_sent = len(resumption.resend)
        self._call_answered = 0
        self.reconnects += 1
        return resumption

    def stream_stats(self, last_server: pb.StreamStats) -> pb.StreamStats:
        """The server's closing stats, made the whole stream's after a resume
        (mean timings stay the last server's)."""
        if self.reconnects == 0:
            return last_server
        stats = pb.StreamStats()
        stats.CopyFrom(last_server)
        stats.frames = self._frames_sent
        stats.dropped = self._frames_dropped
        return stats
