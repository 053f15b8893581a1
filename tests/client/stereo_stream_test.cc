#include "client/stereo_stream.h"

#include <atomic>
#include <chrono>
#include <thread>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "absl/strings/str_cat.h"
#include "client/depth_client.h"
#include "tests/client/fake_depth_service.h"

namespace depth::client {
namespace {

using testing::FakeDepthService;
using testing::FakeServer;

class StereoStreamTest : public ::testing::Test {
 protected:
  StereoFrame Frame(int i) {
    absl::StatusOr<StereoFrame> frame = StereoFrameFromMats(
        cv::Mat(16, 24, CV_8UC3, cv::Scalar::all(i)), cv::Mat(16, 24, CV_8UC3, cv::Scalar::all(i)));
    EXPECT_TRUE(frame.ok());
    frame->tag = absl::StrCat("f", i);
    return *frame;
  }

  std::unique_ptr<StereoStream> Open(int window) {
    StreamOptions options;
    options.window = window;
    absl::StatusOr<std::unique_ptr<StereoStream>> stream = client_->OpenStream(options);
    EXPECT_TRUE(stream.ok()) << stream.status();
    return *std::move(stream);
  }

  FakeServer server_;
  std::unique_ptr<DepthClient> client_ = [this] {
    ClientOptions options;
    options.target = server_.address();
    return *DepthClient::Create(options);
  }();
};

TEST_F(StereoStreamTest, AnswersInOrderThenEndsWithStats) {
  std::unique_ptr<StereoStream> stream = Open(3);
  std::thread writer([&] {
    for (int i = 0; i < 10; ++i) ASSERT_TRUE(stream->Write(Frame(i)).ok());
    ASSERT_TRUE(stream->WritesDone().ok());
  });
  for (int i = 0; i < 10; ++i) {
    absl::StatusOr<std::optional<StereoResult>> result = stream->Read();
    ASSERT_TRUE(result.ok()) << result.status();
    ASSERT_TRUE(result->has_value());
    EXPECT_EQ((*result)->response.tag(), absl::StrCat("f", i));
    EXPECT_EQ((*result)->response.frame_index(), uint64_t(i));
    EXPECT_EQ(cv::norm((*result)->disparity, FakeDepthService::Disparity(24, 16), cv::NORM_INF), 0);
  }
  absl::StatusOr<std::optional<StereoResult>> end = stream->Read();
  ASSERT_TRUE(end.ok());
  EXPECT_FALSE(end->has_value());
  writer.join();
  EXPECT_TRUE(stream->Finish().ok());
  ASSERT_TRUE(stream->stats().has_value());
  EXPECT_EQ(stream->stats()->frames(), 10u);
}

TEST_F(StereoStreamTest, WriteBlocksWhileTheWindowIsFull) {
  server_.service().AllowStreamAnswers(0);
  std::unique_ptr<StereoStream> stream = Open(2);
  ASSERT_TRUE(stream->Write(Frame(0)).ok());
  ASSERT_TRUE(stream->Write(Frame(1)).ok());
  EXPECT_EQ(stream->InFlight(), 2);
  std::atomic<bool> third_written{false};
  std::thread writer([&] {
    EXPECT_TRUE(stream->Write(Frame(2)).ok());
    third_written = true;
  });
  // Give a wrongly non-blocking Write ample time to return.
  while (server_.service().stream_frames() < 1) std::this_thread::yield();
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_FALSE(third_written);
  EXPECT_EQ(stream->InFlight(), 2);

  server_.service().AllowStreamAnswers(-1);
  absl::StatusOr<std::optional<StereoResult>> first = stream->Read();
  ASSERT_TRUE(first.ok() && first->has_value());
  EXPECT_EQ((*first)->response.tag(), "f0");
  writer.join();
  EXPECT_TRUE(third_written);
  ASSERT_TRUE(stream->WritesDone().ok());
  for (const char* tag : {"f1", "f2"}) {
    absl::StatusOr<std::optional<StereoResult>> next = stream->Read();
    ASSERT_TRUE(next.ok() && next->has_value());
    EXPECT_EQ((*next)->response.tag(), tag);
  }
  EXPECT_FALSE(stream->Read()->has_value());
  EXPECT_TRUE(stream->Finish().ok());
}

TEST_F(StereoStreamTest, LatestPolicyAnswersDroppedFramesWithoutMaps) {
  std::unique_ptr<StereoStream> stream = Open(4);
  StereoCallOptions options;
  options.stereo.set_frame_policy(v1::FRAME_POLICY_LATEST);
  ASSERT_TRUE(stream->Write(Frame(0), options).ok());
  ASSERT_TRUE(stream->Write(Frame(1), options).ok());
  ASSERT_TRUE(stream->WritesDone().ok());
  absl::StatusOr<std::optional<StereoResult>> kept = stream->Read();
  absl::StatusOr<std::optional<StereoResult>> dropped = stream->Read();
  ASSERT_TRUE(kept.ok() && kept->has_value() && dropped.ok() && dropped->has_value());
  EXPECT_FALSE((*kept)->response.dropped());
  EXPECT_TRUE((*dropped)->response.dropped());
  EXPECT_TRUE((*dropped)->disparity.empty());
  EXPECT_FALSE(stream->Read()->has_value());
  EXPECT_TRUE(stream->Finish().ok());
  EXPECT_EQ(stream->stats()->dropped(), 1u);
}

TEST_F(StereoStreamTest, FinishReportsTheServerError) {
  server_.service().FailNext(1, grpc::StatusCode::RESOURCE_EXHAUSTED, "too many streams");
  std::unique_ptr<StereoStream> stream = Open(2);
  stream->Write(Frame(0)).IgnoreError();  // May fail once the server has closed.
  EXPECT_FALSE(stream->Read()->has_value());
  const absl::Status status = stream->Finish();
  EXPECT_EQ(status.code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(status.message().find("too many streams"), std::string::npos);
  EXPECT_EQ(stream->Write(Frame(1)).code(), absl::StatusCode::kAborted);
}

TEST_F(StereoStreamTest, CancelUnblocksAWriterAndTheReader) {
  server_.service().AllowStreamAnswers(0);
  std::unique_ptr<StereoStream> stream = Open(1);
  ASSERT_TRUE(stream->Write(Frame(0)).ok());
  std::thread writer([&] { stream->Write(Frame(1)).IgnoreError(); });
  std::thread reader([&] { EXPECT_FALSE(stream->Read()->has_value()); });
  while (server_.service().stream_frames() < 1) std::this_thread::yield();
  stream->Cancel();
  reader.join();
  writer.join();
  EXPECT_EQ(stream->Finish().code(), absl::StatusCode::kCancelled);
}

TEST_F(StereoStreamTest, WritesDoneTwiceAndWriteAfterItAreRejected) {
  std::unique_ptr<StereoStream> stream = Open(2);
  ASSERT_TRUE(stream->WritesDone().ok());
  EXPECT_EQ(stream->WritesDone().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(stream->Write(Frame(0)).code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_FALSE(stream->Read()->has_value());
  EXPECT_TRUE(stream->Finish().ok());
}

v1::StereoCalibration RectifiedCalibration(double baseline) {
  v1::StereoCalibration c;
  for (v1::CameraIntrinsics* camera : {c.mutable_left(), c.mutable_right()}) {
    camera->set_fx(20);
    camera->set_fy(20);
    camera->set_cx(12);
    camera->set_cy(8);
  }
  for (int i = 0; i < 9; ++i) c.add_rotation(i % 4 == 0);
  for (double v : {-baseline, 0.0, 0.0}) c.add_translation(v);
  c.set_rectified(true);
  return c;
}

TEST_F(StereoStreamTest, SendsTheCalibrationWithTheFirstFrameOnlyAndRefusesAChange) {
  std::unique_ptr<StereoStream> stream = Open(4);
  StereoCallOptions options;
  SetOutputs({v1::OUTPUT_DISPARITY, v1::OUTPUT_DEPTH}, &options.stereo);
  options.calibration = RectifiedCalibration(0.5);
  ASSERT_TRUE(stream->Write(Frame(0), options).ok());
  ASSERT_TRUE(stream->Write(Frame(1), options).ok());  // The same again: fine, not resent.
  StereoCallOptions changed = options;
  changed.calibration = RectifiedCalibration(0.25);
  const absl::Status refused = stream->Write(Frame(2), changed);
  EXPECT_EQ(refused.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(refused.message().find("options.calibration"), std::string::npos) << refused;
  StereoCallOptions without = options;
  without.calibration.reset();
  ASSERT_TRUE(stream->Write(Frame(3), without).ok());
  ASSERT_TRUE(stream->WritesDone().ok());
  for (int i : {0, 1, 3}) {
    absl::StatusOr<std::optional<StereoResult>> result = stream->Read();
    ASSERT_TRUE(result.ok() && result->has_value()) << result.status();
    EXPECT_EQ((*result)->response.tag(), absl::StrCat("f", i));
    // The first frame's calibration holds: depth = fx |T| / d.
    EXPECT_LE(cv::norm((*result)->depth, 10.0 / FakeDepthService::Disparity(24, 16), cv::NORM_INF),
              1e-5);
  }
  EXPECT_FALSE(stream->Read()->has_value());
  EXPECT_TRUE(stream->Finish().ok());
  const std::vector<v1::StereoRequest> sent = server_.service().stream_requests();
  ASSERT_EQ(sent.size(), 3u);
  EXPECT_TRUE(sent[0].has_calibration());
  EXPECT_DOUBLE_EQ(sent[0].calibration().translation(0), -0.5);
  EXPECT_FALSE(sent[1].has_calibration());
  EXPECT_FALSE(sent[2].has_calibration());
}

}  // namespace
}  // namespace depth::client
