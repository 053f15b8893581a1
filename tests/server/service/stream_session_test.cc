// StreamSession without gRPC: the test plays the call, answering the
// session's reads and writes by hand.
#include "server/service/stream_session.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "absl/synchronization/mutex.h"
#include "tests/server/fake_engines.h"

namespace depth::server {
namespace {

using depth::v1::StereoRequest;
using depth::v1::StereoResponse;

// Records what the session asks of its call.
class RecordingSink final : public StreamSink {
 public:
  void StartRead(StereoRequest* request) override {
    absl::MutexLock lock(&mu_);
    read_into_ = request;
    ++reads_;
  }
  void StartWrite(const StereoResponse* response) override {
    absl::MutexLock lock(&mu_);
    written_.push_back(*response);
    write_pending_ = true;
  }
  void Finish(const absl::Status& status) override {
    absl::MutexLock lock(&mu_);
    finished_ = true;
    status_ = status;
  }

  // Blocks until a read is pending and returns its buffer.
  StereoRequest* AwaitRead() {
    absl::MutexLock lock(&mu_);
    mu_.Await(absl::Condition(
        +[](RecordingSink* s) ABSL_EXCLUSIVE_LOCKS_REQUIRED(s->mu_) { return s->read_into_ != nullptr; },
        this));
    return std::exchange(read_into_, nullptr);
  }
  bool ReadPending() {
    absl::MutexLock lock(&mu_);
    return read_into_ != nullptr;
  }
  // Blocks until a write is pending (or the call finished); false if finished.
  bool AwaitWrite() {
    absl::MutexLock lock(&mu_);
    mu_.Await(absl::Condition(
        +[](RecordingSink* s) ABSL_EXCLUSIVE_LOCKS_REQUIRED(s->mu_) {
          return s->write_pending_ || s->finished_;
        },
        this));
    const bool pending = write_pending_;
    write_pending_ = false;
    return pending;
  }
  absl::Status AwaitFinish() {
    absl::MutexLock lock(&mu_);
    mu_.Await(absl::Condition(&finished_));
    return status_;
  }
  std::vector<StereoResponse> written() {
    absl::MutexLock lock(&mu_);
    return written_;
  }

 private:
  absl::Mutex mu_;
  StereoRequest* read_into_ ABSL_GUARDED_BY(mu_) = nullptr;
  int reads_ ABSL_GUARDED_BY(mu_) = 0;
  std::vector<StereoResponse> written_ ABSL_GUARDED_BY(mu_);
  bool write_pending_ ABSL_GUARDED_BY(mu_) = false;
  bool finished_ ABSL_GUARDED_BY(mu_) = false;
  absl::Status status_ ABSL_GUARDED_BY(mu_);
};

void SetPair(int width, int height, int seed, StereoRequest* request) {
  for (depth::v1::Image* image : {request->mutable_left(), request->mutable_right()}) {
    cv::Mat rgb(height, width, CV_8UC3);
    cv::theRNG().state = uint64_t(seed++);
    cv::randu(rgb, 0, 255);
    image->set_format(depth::v1::PIXEL_FORMAT_RGB8);
    image->set_width(uint32_t(width));
    image->set_height(uint32_t(height));
    image->set_data(std::string(reinterpret_cast<const char*>(rgb.data), rgb.total() * 3));
  }
}

// A valid calibration of a rectified 32x24 pair with focal length `f`.
depth::v1::StereoCalibration RectifiedCalibration(double f) {
  depth::v1::StereoCalibration c;
  for (depth::v1::CameraIntrinsics* camera : {c.mutable_left(), c.mutable_right()}) {
    camera->set_fx(f);
    camera->set_fy(f);
    camera->set_cx(16);
    camera->set_cy(12);
  }
  for (double r : {1, 0, 0, 0, 1, 0, 0, 0, 1}) c.add_rotation(r);
  for (double t : {-0.1, 0.0, 0.0}) c.add_translation(t);
  c.set_rectified(true);
  return c;
}

class StreamSessionTest : public ::testing::Test {
 protected:
  void SetUp() override {
    PipelineEngines engines;
    engines.stereo = std::make_unique<testing::FakeStereoFactory>(&log_, /*needs_mono=*/false);
    auto pipeline = DepthPipeline::Create(PipelineOptions{}, std::move(engines), nullptr);
    ASSERT_TRUE(pipeline.ok()) << pipeline.status();
    pipeline_ = std::move(*pipeline);
    auto executor = ThreadPoolExecutor::Create({1});
    ASSERT_TRUE(executor.ok());
    executor_ = std::move(*executor);
    env_.call = CallEnvironment{pipeline_.get(), executor_.get(), &metrics_, &info_, &limits_,
                                &RealClock::Get()};
    env_.stream_window = 2;
  }

  // Sends frame `request` into the session's pending read.
  void Send(StreamSession& session, RecordingSink& sink, StereoRequest request) {
    *sink.AwaitRead() = std::move(request);
    session.OnReadDone(true);
  }

  testing::FakeEngineLog log_;
  // Declared before the pipeline, whose completions it runs, so that it is
  // destroyed after the pipeline has drained.
  std::unique_ptr<ThreadPoolExecutor> executor_;
  ServerMetrics metrics_;
  depth::v1::ServerInfo info_;
  RequestLimits limits_;
  std::unique_ptr<DepthPipeline> pipeline_;
  StreamEnvironment env_;
};

TEST_F(StreamSessionTest, AnswersInOrderWithinTheWindowThenStats) {
  RecordingSink sink;
  StreamSession session(env_, &sink, CallStart{});
  session.Start(absl::OkStatus());
  for (int i = 0; i < 2; ++i) {
    StereoRequest r;
    SetPair(32, 24, i, &r);
    r.set_tag("f" + std::to_string(i));
    Send(session, sink, std::move(r));
  }
  // Two frames outstanding fill the window of two: no third read yet.
  ASSERT_TRUE(sink.AwaitWrite());
  EXPECT_FALSE(sink.ReadPending());
  session.OnWriteDone(true);  // frame 0 answered: reading resumes
  StereoRequest last;
  SetPair(32, 24, 7, &last);
  last.set_tag("f2");
  Send(session, sink, std::move(last));
  for (int i = 0; i < 2; ++i) {
    ASSERT_TRUE(sink.AwaitWrite());
    session.OnWriteDone(true);
  }
  sink.AwaitRead();
  session.OnReadDone(false);  // the client half-closes
  ASSERT_TRUE(sink.AwaitWrite());
  session.OnWriteDone(true);
  EXPECT_TRUE(sink.AwaitFinish().ok());
  const std::vector<StereoResponse> written = sink.written();
  ASSERT_EQ(written.size(), 4u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(written[i].frame_index(), uint64_t(i));
    EXPECT_EQ(written[i].tag(), "f" + std::to_string(i));
    EXPECT_GT(written[i].disparity().data().size(), 0u);
  }
  EXPECT_EQ(written[3].stream_stats().frames(), 3u);
  EXPECT_EQ(written[3].stream_stats().dropped(), 0u);
}

// A stream's frames count against its caller's calls in flight: the frame
// beyond the limit ends the stream naming it, the caller and the limit;
// answered frames give their slot back.
TEST_F(StreamSessionTest, AFrameBeyondTheCallersLimitEndsTheStream) {
  InflightLimiter limiter(2);
  env_.limiter = &limiter;
  env_.stream_window = 4;
  // Another call of the same caller holds one slot.
  InflightLimiter::Slot unary = *limiter.Acquire("client:robot-7");
  CallStart call;
  call.caller.id = "client:robot-7";
  call.flow_id = "client:robot-7/stream-0";
  RecordingSink sink;
  StreamSession session(env_, &sink, call);
  session.Start(absl::OkStatus());
  StereoRequest first;
  SetPair(32, 24, 1, &first);
  Send(session, sink, std::move(first));
  ASSERT_TRUE(sink.AwaitWrite());
  session.OnWriteDone(true);  // frame 0 answered: its slot is free again
  EXPECT_EQ(limiter.InFlight("client:robot-7"), 1u);
  for (int i = 1; i < 3; ++i) {
    StereoRequest r;
    SetPair(32, 24, i, &r);
    Send(session, sink, std::move(r));
  }
  while (sink.AwaitWrite()) session.OnWriteDone(true);
  const absl::Status status = sink.AwaitFinish();
  EXPECT_EQ(status.code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(status.message().find("frame 2: client:robot-7"), absl::string_view::npos) << status;
  EXPECT_NE(status.message().find("--max_inflight_per_client=2"), absl::string_view::npos);
  EXPECT_EQ(limiter.InFlight("client:robot-7"), 1u);  // the unary call's only
}

// The idle-stream limit ends a stream only while it waits for its client:
// never with a frame outstanding, nor with activity since the given time.
TEST_F(StreamSessionTest, OnlyAStreamWaitingForItsClientEndsAsIdle) {
  RecordingSink sink;
  StreamSession session(env_, &sink, CallStart{});
  session.Start(absl::OkStatus());
  const absl::Status idle = absl::DeadlineExceededError("idle");
  const absl::Time later = absl::Now() + absl::Hours(1);
  StereoRequest r;
  SetPair(32, 24, 1, &r);
  Send(session, sink, std::move(r));
  EXPECT_FALSE(session.EndIfIdleSince(later, idle));  // computing or being written
  ASSERT_TRUE(sink.AwaitWrite());
  EXPECT_FALSE(session.EndIfIdleSince(later, idle));  // its write not done
  session.OnWriteDone(true);
  EXPECT_FALSE(session.EndIfIdleSince(absl::Now() - absl::Hours(1), idle));  // active since
  EXPECT_TRUE(session.EndIfIdleSince(later, idle));
  EXPECT_EQ(sink.AwaitFinish().code(), absl::StatusCode::kDeadlineExceeded);
  EXPECT_FALSE(session.EndIfIdleSince(later, idle));  // once
  session.OnReadDone(false);  // the read pending at Finish comes back
}

TEST_F(StreamSessionTest, AChangedFrameSizeEndsTheStreamNamingTheFrame) {
  RecordingSink sink;
  StreamSession session(env_, &sink, CallStart{});
  session.Start(absl::OkStatus());
  StereoRequest first, second;
  SetPair(32, 24, 1, &first);
  SetPair(40, 24, 2, &second);
  Send(session, sink, std::move(first));
  Send(session, sink, std::move(second));
  while (sink.AwaitWrite()) session.OnWriteDone(true);
  const absl::Status status = sink.AwaitFinish();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("frame 1: left: size 40x24"), absl::string_view::npos) << status;
}

TEST_F(StreamSessionTest, TheFirstCalibrationHoldsAndAChangeIsRefused) {
  RecordingSink sink;
  StreamSession session(env_, &sink, CallStart{});
  session.Start(absl::OkStatus());
  StereoRequest first, second;
  SetPair(32, 24, 1, &first);
  *first.mutable_calibration() = RectifiedCalibration(100);
  SetPair(32, 24, 2, &second);
  *second.mutable_calibration() = RectifiedCalibration(120);
  Send(session, sink, std::move(first));
  Send(session, sink, std::move(second));
  while (sink.AwaitWrite()) session.OnWriteDone(true);
  const absl::Status status = sink.AwaitFinish();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("frame 1: calibration"), absl::string_view::npos) << status;
}

TEST_F(StreamSessionTest, ABadFrameIsRefusedNamingItAndItsField) {
  RecordingSink sink;
  StreamSession session(env_, &sink, CallStart{});
  session.Start(absl::OkStatus());
  StereoRequest bad;
  SetPair(32, 24, 1, &bad);
  bad.mutable_right()->set_data("short");
  Send(session, sink, std::move(bad));
  const absl::Status status = sink.AwaitFinish();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("frame 0: right.data"), absl::string_view::npos) << status;
  EXPECT_EQ(log_.items.load(), 0);
}

TEST_F(StreamSessionTest, WarmStartOnlyFromAFrameOfTheSameInferenceScale) {
  RecordingSink sink;
  StreamSession session(env_, &sink, CallStart{});
  session.Start(absl::OkStatus());
  depth::v1::StereoOptions full_size;
  full_size.set_warm_start(true);
  depth::v1::StereoOptions halved = full_size;
  halved.set_inference_scale(2);
  // One scene throughout; frames 1 and 2 run at half size, 3 at full size again.
  const depth::v1::StereoOptions* options[] = {&full_size, &halved, &halved, nullptr};
  for (const depth::v1::StereoOptions* frame_options : options) {
    StereoRequest r;
    SetPair(32, 24, 5, &r);
    if (frame_options) *r.mutable_options() = *frame_options;
    Send(session, sink, std::move(r));
    ASSERT_TRUE(sink.AwaitWrite());
    session.OnWriteDone(true);
  }
  sink.AwaitRead();
  session.OnReadDone(false);
  ASSERT_TRUE(sink.AwaitWrite());
  session.OnWriteDone(true);
  ASSERT_TRUE(sink.AwaitFinish().ok());
  const std::vector<StereoResponse> written = sink.written();
  ASSERT_EQ(written.size(), 5u);
  EXPECT_FALSE(written[0].warm_started());
  EXPECT_FALSE(written[1].warm_started()) << "frame 0's state is at another scale";
  EXPECT_FLOAT_EQ(written[1].inference_scale(), 2);
  EXPECT_TRUE(written[2].warm_started());
  EXPECT_FALSE(written[3].warm_started()) << "frame 2's state is at another scale";
  EXPECT_EQ(log_.warm_items.load(), 1);
}

TEST_F(StreamSessionTest, ARefusedCallFinishesWithoutReading) {
  RecordingSink sink;
  StreamSession session(env_, &sink, CallStart{});
  session.Start(absl::UnavailableError("server is shutting down"));
  EXPECT_EQ(sink.AwaitFinish().code(), absl::StatusCode::kUnavailable);
  EXPECT_FALSE(sink.ReadPending());
}

// A drain answers the frames already read, reads no more, then ends the
// stream UNAVAILABLE so that the client resumes elsewhere.
TEST_F(StreamSessionTest, DrainAnswersTheFramesReadThenEndsUnavailable) {
  RecordingSink sink;
  StreamSession session(env_, &sink, CallStart{});
  session.Start(absl::OkStatus());
  for (int i = 0; i < 2; ++i) {
    StereoRequest r;
    SetPair(32, 24, i, &r);
    r.set_tag("f" + std::to_string(i));
    Send(session, sink, std::move(r));
  }
  session.Drain();
  for (int i = 0; i < 2; ++i) {
    ASSERT_TRUE(sink.AwaitWrite());
    session.OnWriteDone(true);
  }
  const absl::Status status = sink.AwaitFinish();
  EXPECT_EQ(status.code(), absl::StatusCode::kUnavailable);
  EXPECT_EQ(status.message(), "server draining");
  const std::vector<StereoResponse> written = sink.written();
  ASSERT_EQ(written.size(), 2u);  // no stats: the stream is not complete
  EXPECT_EQ(written[1].tag(), "f1");
  EXPECT_GT(written[1].disparity().data().size(), 0u);
  EXPECT_FALSE(sink.ReadPending()) << "no read after the window freed up";
}

// A frame that arrives in the read pending when the drain began is left for
// the client to re-send; an idle stream ends at once.
TEST_F(StreamSessionTest, DrainOfAnIdleStreamEndsItAtOnce) {
  RecordingSink sink;
  StreamSession session(env_, &sink, CallStart{});
  session.Start(absl::OkStatus());
  StereoRequest* pending = sink.AwaitRead();
  session.Drain();
  EXPECT_EQ(sink.AwaitFinish().code(), absl::StatusCode::kUnavailable);
  SetPair(32, 24, 1, pending);
  session.OnReadDone(true);
  EXPECT_TRUE(sink.written().empty());
}

TEST_F(StreamSessionTest, DrainBeforeStartEndsWithoutReading) {
  RecordingSink sink;
  StreamSession session(env_, &sink, CallStart{});
  session.Drain();
  session.Start(absl::OkStatus());
  EXPECT_EQ(sink.AwaitFinish().code(), absl::StatusCode::kUnavailable);
  EXPECT_FALSE(sink.ReadPending());
}

// A stream the client has half-closed ends as usual: its stats, then OK.
TEST_F(StreamSessionTest, DrainOfAHalfClosedStreamEndsOk) {
  RecordingSink sink;
  StreamSession session(env_, &sink, CallStart{});
  session.Start(absl::OkStatus());
  StereoRequest r;
  SetPair(32, 24, 3, &r);
  Send(session, sink, std::move(r));
  sink.AwaitRead();
  session.OnReadDone(false);
  session.Drain();
  while (sink.AwaitWrite()) session.OnWriteDone(true);
  EXPECT_TRUE(sink.AwaitFinish().ok());
  const std::vector<StereoResponse> written = sink.written();
  ASSERT_EQ(written.size(), 2u);
  EXPECT_EQ(written[1].stream_stats().frames(), 1u);
}

}  // namespace
}  // namespace depth::server
