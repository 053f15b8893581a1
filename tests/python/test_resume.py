"""_resume.StreamResume on its own: the test plays the calls and passes the time."""
import grpc
import pytest

from depth_client._proto.depth.v1 import depth_service_pb2 as pb
from depth_client._resume import StreamResume, is_server_loss

UNAVAILABLE = grpc.StatusCode.UNAVAILABLE


def frame(i, first=False, policy=pb.FRAME_POLICY_ALL):
    request = pb.StereoRequest(tag=f"f{i}")
    if first:
        request.options.frame_policy = policy
        request.options.warm_start = True
        request.calibration.left.fx = 500
    return request


def answer(index):
    return pb.StereoResponse(frame_index=index)


def resumer(**kwargs):
    kwargs.setdefault("random_unit", lambda: 0.5)  # no jitter
    return StreamResume(10.0, initial_backoff=0.1, max_backoff=0.4, **kwargs)


def test_all_resends_every_unanswered_frame_once_with_the_first_messages_settings():
    resume = resumer()
    assert resume.sent(frame(0, first=True)).HasField("calibration")
    for i in range(1, 5):
        sent = resume.sent(frame(i))
        assert sent is not None and not sent.HasField("options")
    assert resume.answered(answer(0)).frame_index == 0
    assert resume.answered(answer(1)).frame_index == 1
    verdict = resume.lost(UNAVAILABLE, "Socket closed", False, 100.0)
    assert verdict.resume and verdict.wait == pytest.approx(0.1)
    assert resume.sent(frame(5)) is None  # between calls: goes with the resume
    resumption = resume.resume()
    assert [r.tag for r in resumption.resend] == ["f2", "f3", "f4", "f5"]
    assert resumption.resend[0].calibration.left.fx == 500
    assert resumption.resend[0].options.warm_start
    assert not resumption.resend[1].HasField("calibration")
    assert resumption.dropped == []
    assert resume.frames_resent == 3 and resume.reconnects == 1
    assert [resume.answered(answer(k)).frame_index for k in range(4)] == [2, 3, 4, 5]
    with pytest.raises(ValueError, match="answered frame 4 of its call"):
        resume.answered(answer(4))


def test_an_answered_frame_is_never_resent():
    resume = resumer()
    for i in range(3):
        resume.sent(frame(i, first=i == 0))
    for i in range(3):
        resume.answered(answer(i))
    assert resume.lost(UNAVAILABLE, "", False, 0.0).resume
    assert resume.resume().resend == []
    nxt = resume.sent(frame(3))
    assert nxt.HasField("calibration") and nxt.options.warm_start
    assert resume.answered(answer(0)).frame_index == 3


def test_latest_resends_the_newest_and_answers_the_rest_as_dropped():
    resume = resumer()
    resume.sent(frame(0, first=True, policy=pb.FRAME_POLICY_LATEST))
    for i in range(1, 4):
        resume.sent(frame(i))
    resume.answered(answer(0))
    assert resume.lost(grpc.StatusCode.CANCELLED, "server shutdown", False, 0.0).resume
    resumption = resume.resume()
    assert [(d.frame_index, d.tag, d.dropped) for d in resumption.dropped] == \
        [(1, "f1", True), (2, "f2", True)]
    assert [r.tag for r in resumption.resend] == ["f3"]
    assert resume.answered(answer(0)).frame_index == 3
    stats = resume.stream_stats(pb.StreamStats(frames=1))
    assert (stats.frames, stats.dropped) == (4, 2)


@pytest.mark.parametrize("code", [grpc.StatusCode.INVALID_ARGUMENT,
                                  grpc.StatusCode.RESOURCE_EXHAUSTED,
                                  grpc.StatusCode.UNAUTHENTICATED,
                                  grpc.StatusCode.PERMISSION_DENIED,
                                  grpc.StatusCode.DEADLINE_EXCEEDED,
                                  grpc.StatusCode.INTERNAL])
def test_errors_the_request_caused_are_not_resumed(code):
    resume = resumer()
    resume.sent(frame(0, first=True))
    verdict = resume.lost(code, "frame 0: bad", False, 0.0)
    assert not verdict.resume and verdict.details == "frame 0: bad"


def test_server_losses():
    assert is_server_loss(grpc.StatusCode.CANCELLED, "", False)
    assert not is_server_loss(grpc.StatusCode.CANCELLED, "", True)
    assert is_server_loss(grpc.StatusCode.INTERNAL, "Received RST_STREAM with error code 2", False)


def test_backs_off_exponentially_then_gives_up_with_the_last_status():
    resume = resumer()
    resume.sent(frame(0, first=True))
    now, waits = 50.0, []
    while True:
        verdict = resume.lost(UNAVAILABLE, f"refused {len(waits)}", False, now)
        if not verdict.resume:
            break
        waits.append(verdict.wait)
        now += verdict.wait
        resume.resume()
    assert waits[:4] == pytest.approx([0.1, 0.2, 0.4, 0.4])
    assert now == pytest.approx(60.0)
    assert verdict.details.startswith("gave up resuming the stream after 10s")
    assert "refused" in verdict.details


def test_an_answer_on_the_resumed_call_ends_the_outage():
    resume = resumer()
    resume.sent(frame(0, first=True))
    resume.sent(frame(1))
    assert resume.lost(UNAVAILABLE, "", False, 0.0).resume
    resume.resume()
    resume.answered(answer(0))
    verdict = resume.lost(UNAVAILABLE, "", False, 20.0)
    assert verdict.resume and verdict.wait == pytest.approx(0.1)


def test_jitter_and_zero_timeout():
    low = resumer(random_unit=lambda: 0.0, jitter=0.5)
    assert low.lost(UNAVAILABLE, "", False, 0.0).wait == pytest.approx(0.05)
    off = StreamResume(0)
    assert not off.lost(UNAVAILABLE, "gone", False, 0.0).resume
    with pytest.raises(ValueError, match="reconnect_timeout"):
        StreamResume(-1)
