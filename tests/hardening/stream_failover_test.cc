// Streams and calls that lose their replica: two depth_server processes on
// fresh loopback ports, round robin over both, and the replica serving the
// stream killed (-9) or drained (SIGTERM) mid-stream. depthctl and the C++
// library must answer every frame once, in order, with the outputs of a run
// without a failure (the SGBM engine is deterministic); a stream whose only
// replica stays gone fails with UNAVAILABLE once the give-up time passed.
#include <gtest/gtest.h>

#include <signal.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client/depth_client.h"
#include "tests/support/depth_server_ports.h"
#include "tests/support/fixtures.h"
#include "tests/support/http_exchange.h"
#include "tests/support/metrics_text.h"
#include "tests/support/subprocess.h"
#include "tests/support/test_directory.h"

namespace depth::testing {
namespace {

namespace fs = std::filesystem;
using std::chrono::seconds;

constexpr int kFrames = 40;
// Frames answered before the serving replica goes.
constexpr int kAnsweredBeforeFailure = 8;

// A depth_server process on a port of its own choosing.
struct Replica {
  std::unique_ptr<Subprocess> process;
  ServerPorts ports;

  std::string address() const { return absl::StrCat("127.0.0.1:", ports.grpc); }
  double Metric(const std::string& series) const {
    return MetricValue(HttpGet(ports.metrics, "/metrics"), series).value_or(-1);
  }
};

std::optional<Replica> StartReplica() {
  Replica replica;
  replica.process = std::make_unique<Subprocess>(std::vector<std::string>{
      BuiltBinary("depth_server"), "--host=127.0.0.1", "--port=0", "--metrics_port=-1",
      "--stereo_engine=sgbm", "--drain_timeout_s=30", "--lame_duck_ms=0"});
  if (!replica.process->started()) return std::nullopt;
  std::optional<ServerPorts> ports = WaitForServerPorts(*replica.process, seconds(120));
  if (!ports) return std::nullopt;
  replica.ports = *ports;
  return replica;
}

// Frame i: a random texture and its copy shifted by 12 px, 320x240.
void WriteFrames(const fs::path& dir) {
  fs::create_directories(dir / "left");
  fs::create_directories(dir / "right");
  for (int i = 0; i < kFrames; ++i) {
    cv::Mat wide(240, 332, CV_8UC3);
    cv::theRNG().state = uint64_t(1000 + i);
    cv::randu(wide, 0, 255);
    const std::string name = absl::StrFormat("%03d.png", i);
    cv::imwrite((dir / "left" / name).string(), wide(cv::Rect(12, 0, 320, 240)));
    cv::imwrite((dir / "right" / name).string(), wide(cv::Rect(0, 0, 320, 240)));
  }
}

std::string FileBytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// Every file of every frame folder under `out` equals the reference's.
void ExpectSameOutputs(const fs::path& out, const fs::path& reference) {
  for (int i = 0; i < kFrames; ++i) {
    const std::string frame = absl::StrFormat("%06d", i);
    ASSERT_TRUE(fs::is_directory(out / frame)) << "frame " << frame << " not written";
    int files = 0;
    for (const fs::directory_entry& file : fs::directory_iterator(reference / frame)) {
      ++files;
      EXPECT_EQ(FileBytes(file.path()), FileBytes(out / frame / file.path().filename()))
          << frame << "/" << file.path().filename().string() << " differs";
    }
    EXPECT_GT(files, 0);
  }
  EXPECT_FALSE(fs::exists(out / absl::StrFormat("%06d", kFrames))) << "a frame answered twice";
}

Subprocess StartDepthctl(const std::string& target, const fs::path& frames, const fs::path& out,
                         const std::vector<std::string>& extra = {}) {
  std::vector<std::string> argv = {BuiltBinary("depthctl"), "stream", "--server=" + target,
                                   "--left_glob=" + (frames / "left" / "*.png").string(),
                                   "--right_glob=" + (frames / "right" / "*.png").string(),
                                   "--out_dir=" + out.string(), "--outputs=disparity"};
  argv.insert(argv.end(), extra.begin(), extra.end());
  return Subprocess(argv);
}

// Polls (bounded) until `done` holds.
template <typename Predicate>
bool WaitUntil(Predicate done, seconds timeout) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (!done()) {
    if (std::chrono::steady_clock::now() > end) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return true;
}

class StreamFailoverTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = FreshTestDirectory();
    WriteFrames(dir_ / "frames");
    for (int i = 0; i < 2; ++i) {
      std::optional<Replica> replica = StartReplica();
      ASSERT_TRUE(replica.has_value()) << "depth_server did not start";
      replicas_.push_back(std::move(*replica));
    }
    target_ = absl::StrCat("ipv4:", replicas_[0].address(), ",", replicas_[1].address());
  }
  void TearDown() override { fs::remove_all(dir_); }

  // The outputs of a stream without a failure, on replica 0 alone.
  fs::path Reference() {
    const fs::path out = dir_ / "reference";
    Subprocess run = StartDepthctl(replicas_[0].address(), dir_ / "frames", out);
    EXPECT_EQ(run.Wait(), 0) << run.output();
    return out;
  }

  // The replica with the stream open (waits for it); -1 if none.
  int ServingReplica() {
    int serving = -1;
    WaitUntil(
        [&] {
          for (int i = 0; i < 2; ++i) {
            if (replicas_[i].Metric("depth_inflight_streams") == 1) serving = i;
          }
          return serving >= 0;
        },
        seconds(30));
    return serving;
  }

  // depthctl over both replicas loses the serving one after about 8 frames
  // to `signal_number`, and still writes every frame.
  void DepthctlSurvives(int signal_number) {
    const fs::path reference = Reference();
    const fs::path out = dir_ / "out";
    Subprocess run = StartDepthctl(target_, dir_ / "frames", out);
    ASSERT_TRUE(WaitUntil(
        [&] { return fs::exists(out / absl::StrFormat("%06d", kAnsweredBeforeFailure - 1)); },
        seconds(120)))
        << run.output();
    const int serving = ServingReplica();
    ASSERT_GE(serving, 0) << "no replica has the stream open";
    replicas_[serving].process->Signal(signal_number);
    EXPECT_EQ(run.Wait(), 0) << run.output();
    EXPECT_NE(run.output().find("frames=40 "), std::string::npos) << run.output();
    EXPECT_NE(run.output().find("reconnects=1"), std::string::npos) << run.output();
    EXPECT_NE(run.output().find("depthctl: stream resumed (reconnect 1"), std::string::npos)
        << run.output();
    ExpectSameOutputs(out, reference);
    if (signal_number == SIGTERM) {
      EXPECT_EQ(replicas_[serving].process->Wait(), 0) << replicas_[serving].process->output();
    }
    std::printf("%s\n", run.output().c_str());
  }

  // The C++ library over both replicas: the serving one gets `signal_number`
  // after 8 answers; all 40 come, in order, equal to a run on one replica. A
  // `window` above the server's (4) has the re-sent frames wait for answers.
  void LibrarySurvives(int signal_number, int window) {
    std::vector<client::StereoFrame> frames;
    for (int i = 0; i < kFrames; ++i) {
      const std::string name = absl::StrFormat("%03d.png", i);
      absl::StatusOr<client::StereoFrame> frame = client::StereoFrameFromFiles(
          (dir_ / "frames" / "left" / name).string(), (dir_ / "frames" / "right" / name).string());
      ASSERT_TRUE(frame.ok()) << frame.status();
      frame->tag = name;
      frames.push_back(*std::move(frame));
    }
    const std::vector<cv::Mat> reference = Stream(replicas_[0].address(), frames, -1, window);
    ASSERT_EQ(reference.size(), size_t(kFrames));
    const std::vector<cv::Mat> resumed = Stream(target_, frames, signal_number, window);
    ASSERT_EQ(resumed.size(), size_t(kFrames));
    for (int i = 0; i < kFrames; ++i) {
      EXPECT_EQ(cv::norm(resumed[i], reference[i], cv::NORM_INF), 0) << "frame " << i;
    }
  }

  // The disparities a stream of `frames` answers, checking order; with a
  // signal, the serving replica gets it after kAnsweredBeforeFailure answers.
  std::vector<cv::Mat> Stream(const std::string& target,
                              const std::vector<client::StereoFrame>& frames, int signal_number,
                              int window) {
    client::ClientOptions options;
    options.target = target;
    std::unique_ptr<client::DepthClient> depth = *client::DepthClient::Create(options);
    client::StreamOptions stream_options;
    stream_options.window = window;
    std::unique_ptr<client::StereoStream> stream = *depth->OpenStream(stream_options);
    std::thread writer([&] {
      for (const client::StereoFrame& frame : frames) {
        if (!stream->Write(frame).ok()) break;
      }
      stream->WritesDone().IgnoreError();
    });
    std::vector<cv::Mat> disparities;
    while (true) {
      absl::StatusOr<std::optional<client::StereoResult>> result = stream->Read();
      EXPECT_TRUE(result.ok()) << result.status();
      if (!result.ok() || !result->has_value()) break;
      const size_t i = disparities.size();
      EXPECT_EQ((*result)->response.frame_index(), i);
      EXPECT_EQ((*result)->response.tag(), frames[i].tag);
      EXPECT_FALSE((*result)->response.dropped());
      disparities.push_back((*result)->disparity.clone());
      if (signal_number >= 0 && disparities.size() == kAnsweredBeforeFailure) {
        const int serving = ServingReplica();
        EXPECT_GE(serving, 0);
        if (serving >= 0) replicas_[serving].process->Signal(signal_number);
      }
    }
    writer.join();
    EXPECT_TRUE(stream->Finish().ok());
    EXPECT_EQ(stream->reconnects(), signal_number >= 0 ? 1 : 0);
    if (stream->stats()) EXPECT_EQ(stream->stats()->frames(), frames.size());
    return disparities;
  }

  fs::path dir_;
  std::vector<Replica> replicas_;
  std::string target_;
};

TEST_F(StreamFailoverTest, DepthctlStreamSurvivesTheServingReplicaKilled) {
  DepthctlSurvives(SIGKILL);
}

TEST_F(StreamFailoverTest, DepthctlStreamSurvivesTheServingReplicaDrained) {
  DepthctlSurvives(SIGTERM);
}

TEST_F(StreamFailoverTest, LibraryStreamSurvivesTheServingReplicaKilled) {
  LibrarySurvives(SIGKILL, 4);
}

TEST_F(StreamFailoverTest, LibraryStreamWiderThanTheServersWindowSurvivesAKill) {
  LibrarySurvives(SIGKILL, 12);
}

TEST_F(StreamFailoverTest, LibraryStreamSurvivesTheServingReplicaDrained) {
  LibrarySurvives(SIGTERM, 4);
}

// The only replica is killed and stays gone: depthctl gives up after the
// give-up time, exiting non-zero with UNAVAILABLE.
TEST_F(StreamFailoverTest, AStreamWhoseOnlyReplicaStaysGoneFailsAfterTheGiveUpTime) {
  const fs::path out = dir_ / "out";
  Subprocess run = StartDepthctl(replicas_[1].address(), dir_ / "frames", out,
                                 {"--reconnect_timeout_ms=1500"});
  ASSERT_TRUE(WaitUntil([&] { return fs::exists(out / "000001"); }, seconds(120)))
      << run.output();
  replicas_[1].process->Signal(SIGKILL);
  const auto killed = std::chrono::steady_clock::now();
  EXPECT_NE(run.Wait(), 0) << run.output();
  const double waited =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - killed).count();
  EXPECT_GE(waited, 1.5) << run.output();
  EXPECT_LT(waited, 30) << run.output();
  EXPECT_NE(run.output().find("UNAVAILABLE"), std::string::npos) << run.output();
  EXPECT_NE(run.output().find("gave up resuming the stream after"), std::string::npos)
      << run.output();
  std::printf("%s\n", run.output().c_str());
}

// Unary calls in flight on a replica killed mid-call are retried on the
// other: every call of the load succeeds.
TEST_F(StreamFailoverTest, UnaryCallsCutOffByAKilledReplicaAreRetried) {
  client::ClientOptions options;
  options.target = target_;
  std::unique_ptr<client::DepthClient> depth = *client::DepthClient::Create(options);
  absl::StatusOr<client::StereoFrame> frame =
      client::StereoFrameFromFiles((dir_ / "frames" / "left" / "000.png").string(),
                                   (dir_ / "frames" / "right" / "000.png").string());
  ASSERT_TRUE(frame.ok());
  const std::string in_flight = R"(depth_inflight_requests{rpc="EstimateStereo"})";
  std::atomic<int> failures{0}, successes{0};
  std::vector<std::thread> callers;
  for (int c = 0; c < 4; ++c) {
    callers.emplace_back([&] {
      for (int i = 0; i < 6; ++i) {
        absl::StatusOr<client::StereoResult> result = depth->EstimateStereo(*frame);
        if (result.ok()) {
          ++successes;
        } else {
          ++failures;
          ADD_FAILURE() << result.status();
        }
      }
    });
  }
  // Kill replica 1 while it computes a call.
  ASSERT_TRUE(WaitUntil([&] { return replicas_[1].Metric(in_flight) > 0; }, seconds(60)));
  replicas_[1].process->Signal(SIGKILL);
  for (std::thread& t : callers) t.join();
  EXPECT_EQ(failures.load(), 0);
  EXPECT_EQ(successes.load(), 24);
}

}  // namespace
}  // namespace depth::testing
