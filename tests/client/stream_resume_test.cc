// StreamResume on its own: the test plays the calls, and time is passed in.
#include "client/stream_resume.h"

#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "absl/strings/str_cat.h"

namespace depth::client {
namespace {

const absl::Time kT0 = absl::FromUnixSeconds(1000);

ResumeOptions Options() {
  ResumeOptions options;
  options.reconnect_timeout = absl::Seconds(10);
  options.initial_backoff = absl::Milliseconds(100);
  options.max_backoff = absl::Milliseconds(400);
  options.backoff_multiplier = 2;
  options.jitter = 0.5;
  options.random_unit = [] { return 0.5; };  // no jitter
  return options;
}

v1::StereoRequest Frame(int i, bool first = false) {
  v1::StereoRequest request;
  request.set_tag(absl::StrCat("f", i));
  if (first) {
    request.mutable_options()->set_frame_policy(v1::FRAME_POLICY_ALL);
    request.mutable_options()->set_warm_start(true);
    request.mutable_options()->set_priority(v1::PRIORITY_HIGH);
    request.mutable_calibration()->mutable_left()->set_fx(500);
  }
  return request;
}

// The answer a call's server gives to its `index`-th message.
v1::StereoResponse Answer(uint64_t index, const std::string& tag) {
  v1::StereoResponse response;
  response.set_frame_index(index);
  response.set_tag(tag);
  return response;
}

const absl::Status kLost = absl::UnavailableError("Socket closed");

TEST(StreamResumeTest, AllResendsEveryUnansweredFrameOnceAndRenumbersAnswers) {
  StreamResume resume = *StreamResume::Create(Options());
  ASSERT_TRUE(resume.Sent(Frame(0, true)).has_value());
  for (int i = 1; i < 5; ++i) ASSERT_TRUE(resume.Sent(Frame(i)).has_value());
  // Frames 0 and 1 answered, then the server dies.
  EXPECT_EQ(resume.Answered(Answer(0, "f0"))->frame_index(), 0u);
  EXPECT_EQ(resume.Answered(Answer(1, "f1"))->frame_index(), 1u);
  const StreamResume::Verdict verdict = resume.Lost(kLost, false, kT0);
  ASSERT_TRUE(verdict.resume);
  EXPECT_EQ(verdict.wait, absl::Milliseconds(100));
  // Written while no call is open: it waits for the resume.
  EXPECT_FALSE(resume.Sent(Frame(5)).has_value());

  const StreamResume::Resumption resumption = resume.Resume();
  EXPECT_TRUE(resumption.dropped.empty());
  ASSERT_EQ(resumption.resend.size(), 4u);
  for (size_t k = 0; k < 4; ++k) EXPECT_EQ(resumption.resend[k].tag(), absl::StrCat("f", k + 2));
  // The new call's first message carries the stream's calibration and settings.
  EXPECT_TRUE(resumption.resend[0].has_calibration());
  EXPECT_EQ(resumption.resend[0].calibration().left().fx(), 500);
  EXPECT_TRUE(resumption.resend[0].options().warm_start());
  EXPECT_EQ(resumption.resend[0].options().priority(), v1::PRIORITY_HIGH);
  EXPECT_FALSE(resumption.resend[1].has_calibration());
  EXPECT_EQ(resume.frames_resent(), 3);  // frame 5 goes for the first time
  EXPECT_EQ(resume.reconnects(), 1);

  // The new server numbers from 0; the caller sees its own indices.
  for (uint64_t k = 0; k < 4; ++k) {
    absl::StatusOr<v1::StereoResponse> answer = resume.Answered(Answer(k, "x"));
    ASSERT_TRUE(answer.ok()) << answer.status();
    EXPECT_EQ(answer->frame_index(), k + 2);
  }
  EXPECT_EQ(resume.unanswered(), 0u);
  // Nothing is left to answer: a further answer is the server's error.
  EXPECT_EQ(resume.Answered(Answer(4, "x")).status().code(), absl::StatusCode::kInternal);
}

TEST(StreamResumeTest, AnAnsweredFrameIsNeverResent) {
  StreamResume resume = *StreamResume::Create(Options());
  for (int i = 0; i < 3; ++i) resume.Sent(Frame(i, i == 0));
  for (uint64_t i = 0; i < 3; ++i) ASSERT_TRUE(resume.Answered(Answer(i, "")).ok());
  ASSERT_TRUE(resume.Lost(kLost, false, kT0).resume);
  EXPECT_TRUE(resume.Resume().resend.empty());
  // The next frame is the new call's first: it carries the calibration.
  std::optional<v1::StereoRequest> next = resume.Sent(Frame(3));
  ASSERT_TRUE(next.has_value());
  EXPECT_TRUE(next->has_calibration());
  EXPECT_EQ(next->options().frame_policy(), v1::FRAME_POLICY_ALL);
  EXPECT_EQ(resume.Answered(Answer(0, "f3"))->frame_index(), 3u);
  EXPECT_EQ(resume.frames_resent(), 0);
}

TEST(StreamResumeTest, AnAnswerOutOfOrderIsAnError) {
  StreamResume resume = *StreamResume::Create(Options());
  resume.Sent(Frame(0, true));
  resume.Sent(Frame(1));
  const absl::Status status = resume.Answered(Answer(1, "f1")).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInternal);
  EXPECT_NE(status.message().find("answered frame 1 of its call, expected frame 0"),
            std::string::npos)
      << status;
}

TEST(StreamResumeTest, LatestResendsTheNewestAndAnswersTheRestAsDropped) {
  StreamResume resume = *StreamResume::Create(Options());
  v1::StereoRequest first = Frame(0, true);
  first.mutable_options()->set_frame_policy(v1::FRAME_POLICY_LATEST);
  resume.Sent(first);
  for (int i = 1; i < 4; ++i) resume.Sent(Frame(i));
  ASSERT_TRUE(resume.Answered(Answer(0, "f0")).ok());
  ASSERT_TRUE(resume.Lost(kLost, false, kT0).resume);
  const StreamResume::Resumption resumption = resume.Resume();
  ASSERT_EQ(resumption.dropped.size(), 2u);
  EXPECT_EQ(resumption.dropped[0].frame_index(), 1u);
  EXPECT_EQ(resumption.dropped[0].tag(), "f1");
  EXPECT_TRUE(resumption.dropped[0].dropped());
  EXPECT_EQ(resumption.dropped[1].frame_index(), 2u);
  ASSERT_EQ(resumption.resend.size(), 1u);
  EXPECT_EQ(resumption.resend[0].tag(), "f3");
  EXPECT_EQ(resumption.resend[0].options().frame_policy(), v1::FRAME_POLICY_LATEST);
  EXPECT_EQ(resume.Answered(Answer(0, "f3"))->frame_index(), 3u);
  v1::StreamStats server;
  server.set_frames(1);
  EXPECT_EQ(resume.StreamStats(server).frames(), 4u);
  EXPECT_EQ(resume.StreamStats(server).dropped(), 2u);
}

TEST(StreamResumeTest, ErrorsTheRequestCausedAndTheCallersCancelAreNotResumed) {
  for (const absl::Status& status :
       {absl::InvalidArgumentError("frame 3: left: bad"), absl::ResourceExhaustedError("limit"),
        absl::UnauthenticatedError("token"), absl::PermissionDeniedError("class"),
        absl::DeadlineExceededError("deadline"), absl::InternalError("frame 2: engine")}) {
    StreamResume resume = *StreamResume::Create(Options());
    resume.Sent(Frame(0, true));
    const StreamResume::Verdict verdict = resume.Lost(status, false, kT0);
    EXPECT_FALSE(verdict.resume) << status;
    EXPECT_EQ(verdict.status, status);
  }
  StreamResume resume = *StreamResume::Create(Options());
  EXPECT_FALSE(resume.Lost(absl::CancelledError("cancelled"), true, kT0).resume);
  EXPECT_TRUE(StreamResume::IsServerLoss(absl::CancelledError("server shutdown"), false));
  EXPECT_TRUE(StreamResume::IsServerLoss(
      absl::InternalError("Received RST_STREAM with error code 2"), false));
  EXPECT_TRUE(StreamResume::IsServerLoss(absl::UnknownError("Stream removed"), false));
}

TEST(StreamResumeTest, BacksOffExponentiallyThenGivesUpWithTheLastStatus) {
  StreamResume resume = *StreamResume::Create(Options());
  resume.Sent(Frame(0, true));
  absl::Time now = kT0;
  std::vector<absl::Duration> waits;
  while (true) {
    const StreamResume::Verdict verdict =
        resume.Lost(absl::UnavailableError(absl::StrCat("refused at ", waits.size())), false, now);
    if (!verdict.resume) {
      EXPECT_EQ(verdict.status.code(), absl::StatusCode::kUnavailable);
      EXPECT_NE(verdict.status.message().find("gave up resuming the stream after 10s"),
                std::string::npos)
          << verdict.status;
      EXPECT_NE(verdict.status.message().find("refused at"), std::string::npos);
      break;
    }
    waits.push_back(verdict.wait);
    now += verdict.wait;
    // Each new call is refused at once: no answer ends the outage.
    EXPECT_EQ(resume.Resume().resend.size(), 1u);
  }
  ASSERT_GE(waits.size(), 4u);
  EXPECT_EQ(waits[0], absl::Milliseconds(100));
  EXPECT_EQ(waits[1], absl::Milliseconds(200));
  EXPECT_EQ(waits[2], absl::Milliseconds(400));
  EXPECT_EQ(waits[3], absl::Milliseconds(400));  // max_backoff
  // The last wait ends at the give-up time, not past it.
  EXPECT_EQ(now, kT0 + absl::Seconds(10));
}

TEST(StreamResumeTest, AnAnswerOnTheResumedCallEndsTheOutage) {
  StreamResume resume = *StreamResume::Create(Options());
  resume.Sent(Frame(0, true));
  resume.Sent(Frame(1));
  ASSERT_TRUE(resume.Lost(kLost, false, kT0).resume);
  resume.Resume();
  ASSERT_TRUE(resume.Lost(kLost, false, kT0 + absl::Seconds(9)).resume);
  resume.Resume();
  ASSERT_TRUE(resume.Answered(Answer(0, "f0")).ok());
  // 20 s after the first loss, but a new outage: resumed, from the first backoff.
  const StreamResume::Verdict verdict = resume.Lost(kLost, false, kT0 + absl::Seconds(20));
  EXPECT_TRUE(verdict.resume);
  EXPECT_EQ(verdict.wait, absl::Milliseconds(100));
  EXPECT_EQ(resume.Resume().resend.size(), 1u);
  EXPECT_EQ(resume.reconnects(), 3);
}

TEST(StreamResumeTest, JitterSpreadsTheWait) {
  ResumeOptions options = Options();
  double draw = 0;
  options.random_unit = [&draw] { return draw; };
  StreamResume low = *StreamResume::Create(options);
  EXPECT_EQ(low.Lost(kLost, false, kT0).wait, absl::Milliseconds(50));
  draw = 0.999999;
  StreamResume high = *StreamResume::Create(options);
  EXPECT_NEAR(absl::ToDoubleMilliseconds(high.Lost(kLost, false, kT0).wait), 150, 0.01);
}

TEST(StreamResumeTest, ZeroTimeoutTurnsResumingOff) {
  ResumeOptions options = Options();
  options.reconnect_timeout = absl::ZeroDuration();
  StreamResume resume = *StreamResume::Create(options);
  resume.Sent(Frame(0, true));
  const StreamResume::Verdict verdict = resume.Lost(kLost, false, kT0);
  EXPECT_FALSE(verdict.resume);
  EXPECT_EQ(verdict.status, kLost);
}

TEST(StreamResumeTest, CreateRefusesBadOptionsNamingTheField) {
  ResumeOptions options = Options();
  options.reconnect_timeout = absl::Seconds(-1);
  EXPECT_NE(StreamResume::Create(options).status().message().find("reconnect_timeout"),
            std::string::npos);
  options = Options();
  options.backoff_multiplier = 0.5;
  EXPECT_NE(StreamResume::Create(options).status().message().find("backoff_multiplier"),
            std::string::npos);
  options = Options();
  options.jitter = 2;
  EXPECT_NE(StreamResume::Create(options).status().message().find("jitter"), std::string::npos);
}

}  // namespace
}  // namespace depth::client
