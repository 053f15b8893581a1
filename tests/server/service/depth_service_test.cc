// The service end to end over loopback gRPC, against an in-process server.
#include <gtest/gtest.h>

#include <cmath>

#include <grpcpp/grpcpp.h>

#include <cstring>
#include <optional>
#include <thread>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/clock.h"
#include "depth/v1/depth_service.grpc.pb.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "server/app/depth_server.h"
#include "tests/server/fake_engines.h"
#include "tests/server/test_engines.h"
#include "tests/support/metrics_text.h"

namespace depth::server {
namespace {

using depth::v1::StereoRequest;
using depth::v1::StereoResponse;
using testing::FakeEngineLog;

cv::Mat RandomImage(int w, int h, int seed) {
  cv::Mat m(h, w, CV_8UC3);
  cv::RNG rng(seed);
  rng.fill(m, cv::RNG::UNIFORM, 0, 255);
  return m;
}

void SetRaw(const cv::Mat& rgb, depth::v1::Image* image) {
  image->set_format(depth::v1::PIXEL_FORMAT_RGB8);
  image->set_width(uint32_t(rgb.cols));
  image->set_height(uint32_t(rgb.rows));
  image->set_data(reinterpret_cast<const char*>(rgb.data), rgb.total() * 3);
}

StereoRequest PairRequest(int w, int h, int seed, const std::string& tag = "") {
  StereoRequest r;
  r.set_tag(tag);
  SetRaw(RandomImage(w, h, seed), r.mutable_left());
  SetRaw(RandomImage(w, h, seed + 1), r.mutable_right());
  return r;
}

cv::Mat MapOf(const depth::v1::Map& map) {
  EXPECT_EQ(map.encoding(), depth::v1::MAP_ENCODING_FLOAT32);
  cv::Mat m(int(map.height()), int(map.width()), CV_32F);
  EXPECT_EQ(map.data().size(), m.total() * 4);
  std::memcpy(m.data, map.data().data(), std::min(map.data().size(), m.total() * 4));
  return m;
}

struct ServerSetup {
  bool sgbm = false;
  bool with_mono = true;
  bool needs_mono = false;
  size_t max_batch_size = 1;
  int64_t max_queue_delay_us = 0;
  size_t max_queue = 64;
  uint32_t stream_window = 4;
  uint32_t max_inflight_per_client = 0;
  uint64_t max_pixels = 4096ull * 4096ull;
  // The server's clock: real, or the fixture's fake one.
  bool fake_clock = false;
};

// Two calls race for the one place in the stereo queue (max_queue 1) behind
// a held worker: one is refused at once, and once its answer is in, the other
// is known to be queued.
class QueuedCall {
 public:
  explicit QueuedCall(depth::v1::DepthService::Stub* stub) {
    for (int i = 0; i < 2; ++i) {
      callers_[i] = std::thread([this, stub, i] {
        contexts_[i].set_deadline(absl::ToChronoTime(absl::Now() + absl::Seconds(60)));
        StereoResponse response;
        grpc::Status status =
            stub->EstimateStereo(&contexts_[i], PairRequest(16, 16, 2), &response);
        absl::MutexLock lock(&mu_);
        statuses_[i] = std::move(status);
        if (first_answered_ < 0) first_answered_ = i;
      });
    }
    absl::MutexLock lock(&mu_);
    const auto one_answered = [this]() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
      return first_answered_ >= 0;
    };
    mu_.Await(absl::Condition(&one_answered));
    queued_ = 1 - first_answered_;
  }

  ~QueuedCall() {
    for (std::thread& caller : callers_) {
      if (caller.joinable()) caller.join();
    }
  }

  grpc::Status refusal() {
    absl::MutexLock lock(&mu_);
    return statuses_[1 - queued_];
  }

  // The queued call's.
  grpc::ClientContext& context() { return contexts_[queued_]; }

  // Waits for the queued call's answer.
  grpc::Status Answer() {
    callers_[queued_].join();
    absl::MutexLock lock(&mu_);
    return statuses_[queued_];
  }

 private:
  absl::Mutex mu_;
  grpc::ClientContext contexts_[2];
  grpc::Status statuses_[2] ABSL_GUARDED_BY(mu_);
  int first_answered_ ABSL_GUARDED_BY(mu_) = -1;
  int queued_ = 0;
  std::thread callers_[2];
};

// What the server has learnt that its replies do not show: tests wait for it.
class ServiceEvents final : public ServiceObserver {
 public:
  void OnUnaryCancelled(absl::string_view) override {
    absl::MutexLock lock(&mu_);
    ++cancelled_;
  }
  void OnStreamFrameDropped() override {
    absl::MutexLock lock(&mu_);
    ++dropped_;
  }
  // Each waits until the count reaches `n` (true) or 10 s pass (false).
  bool AwaitCancelled(int n) { return AwaitCount(&cancelled_, n); }
  bool AwaitDropped(int n) { return AwaitCount(&dropped_, n); }

 private:
  bool AwaitCount(const int* count, int n) {
    absl::MutexLock lock(&mu_);
    const auto reached = [count, n]() { return *count >= n; };
    return mu_.AwaitWithTimeout(absl::Condition(&reached), absl::Seconds(10));
  }

  absl::Mutex mu_;
  int cancelled_ ABSL_GUARDED_BY(mu_) = 0;
  int dropped_ ABSL_GUARDED_BY(mu_) = 0;
};

class DepthServiceTest : public ::testing::Test {
 protected:
  void StartServer(const ServerSetup& setup) {
    DepthServerOptions options;
    options.host = "127.0.0.1";
    options.port = 0;
    options.metrics_port = 0;
    options.build_engines = testing::BuildWith([this, setup](const EngineContext& context) {
      PipelineEngines engines;
      if (setup.sgbm) {
        engines.stereo = testing::Sgbm(context);
      } else {
        engines.stereo =
            std::make_unique<testing::FakeStereoFactory>(&stereo_log_, setup.needs_mono);
      }
      if (setup.with_mono) engines.vfm = std::make_unique<testing::FakeMonoFactory>(&mono_log_);
      return engines;
    });
    for (WorkerPoolOptions* pool : {&options.pipeline.stereo_pool, &options.pipeline.vfm_pool}) {
      pool->batching.max_batch_size = setup.max_batch_size;
      pool->batching.max_queue_delay_us = setup.max_queue_delay_us;
      pool->batching.max_queue = setup.max_queue;
    }
    options.service.stream_window = setup.stream_window;
    options.service.max_inflight_per_client = setup.max_inflight_per_client;
    options.service.observer = &events_;
    options.service.limits.image.max_pixels = setup.max_pixels;
    if (setup.fake_clock) options.clock = &clock_;
    auto server = DepthServer::Start(std::move(options));
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = std::move(*server);
    channel_ = grpc::CreateChannel(absl::StrCat("127.0.0.1:", server_->port()),
                                   grpc::InsecureChannelCredentials());
    stub_ = depth::v1::DepthService::NewStub(channel_);
  }

  grpc::Status Stereo(const StereoRequest& request, StereoResponse* response,
                      absl::Duration timeout = absl::Seconds(60)) {
    grpc::ClientContext context;
    context.set_deadline(absl::ToChronoTime(absl::Now() + timeout));
    return stub_->EstimateStereo(&context, request, response);
  }

  // Closes the stereo gate and starts a call whose batch it then holds: the
  // stereo worker is busy until the test opens the gate. The call must
  // succeed once it does.
  std::thread OccupyStereoWorker() {
    stereo_log_.gate.Close();
    std::thread caller([this] {
      StereoResponse response;
      grpc::Status status = Stereo(PairRequest(16, 16, 1), &response);
      EXPECT_TRUE(status.ok()) << status.error_message();
    });
    stereo_log_.gate.AwaitArrivals(1);
    return caller;
  }

  // The stereo queue is FIFO and takes one item per batch, so this call is
  // answered only once every item queued before it was computed or dropped.
  void AwaitStereoQueueDrained() {
    StereoResponse response;
    ASSERT_TRUE(Stereo(PairRequest(16, 16, 3), &response).ok());
  }

  // Shuts the server down. gRPC returns from it only once every call's
  // reactor is done (OnDone, where the open-streams gauge drops), so the
  // gauge has settled; a stream left open would hold it until the drain
  // deadline, where gRPC cancels it, so returning sooner shows that nothing
  // was left open.
  void ShutDownExpectingNoOpenStream() {
    const absl::Duration drain = absl::Seconds(30);
    const absl::Time start = absl::Now();
    server_->Shutdown(drain);
    EXPECT_LT(absl::Now() - start, drain);
    EXPECT_NE(server_->metrics().Serialize().find("depth_inflight_streams 0"), std::string::npos);
  }

  FakeEngineLog stereo_log_, mono_log_;
  ServiceEvents events_;
  FakeClock clock_;
  std::unique_ptr<DepthServer> server_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<depth::v1::DepthService::Stub> stub_;
};

TEST_F(DepthServiceTest, UnaryStereoWithSgbmReturnsMapsTimingsAndIdentity) {
  ServerSetup setup;
  setup.sgbm = true;
  setup.with_mono = false;
  StartServer(setup);
  StereoRequest request = PairRequest(96, 64, 1, "pair-1");
  request.mutable_options()->set_focal_baseline(100.0);
  StereoResponse response;
  grpc::Status status = Stereo(request, &response);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(response.tag(), "pair-1");
  EXPECT_EQ(response.disparity().width(), 96u);
  EXPECT_EQ(response.disparity().height(), 64u);
  EXPECT_TRUE(response.has_confidence());
  EXPECT_TRUE(response.has_depth());
  EXPECT_FALSE(response.has_mono_left());
  EXPECT_EQ(response.stereo_model().engine(), "sgbm");
  EXPECT_GT(response.timings().total_ms(), 0.0);
  EXPECT_GE(response.timings().total_ms(), response.timings().stereo_ms());
  const cv::Mat d = MapOf(response.disparity()), z = MapOf(response.depth());
  for (int i = 0; i < int(d.total()); ++i) {
    const float di = d.at<float>(i), zi = z.at<float>(i);
    if (di > 0) EXPECT_NEAR(zi, 100.0f / di, 1e-3f * zi);
    else EXPECT_TRUE(std::isnan(zi));  // metric outputs mark holes NaN
  }
}

TEST_F(DepthServiceTest, MonoIsNormalisedPerImageAndStatesTheRawRange) {
  StartServer({});
  depth::v1::MonoRequest request;
  request.set_tag("m");
  cv::Mat image = RandomImage(40, 30, 3);
  SetRaw(image, request.mutable_image());
  depth::v1::MonoResponse response;
  grpc::ClientContext context;
  ASSERT_TRUE(stub_->EstimateMono(&context, request, &response).ok());
  EXPECT_EQ(response.tag(), "m");
  const cv::Mat mono = MapOf(response.mono());
  double lo, hi;
  cv::minMaxLoc(mono, &lo, &hi);
  EXPECT_FLOAT_EQ(float(lo), 0.0f);
  EXPECT_FLOAT_EQ(float(hi), 1.0f);
  EXPECT_LT(response.raw_min(), response.raw_max());
  EXPECT_EQ(response.vfm_model().engine(), "fake_mono");
}

TEST_F(DepthServiceTest, MonoWithoutAModelIsAFailedPrecondition) {
  ServerSetup setup;
  setup.with_mono = false;
  StartServer(setup);
  depth::v1::MonoRequest request;
  SetRaw(RandomImage(8, 8, 1), request.mutable_image());
  depth::v1::MonoResponse response;
  grpc::ClientContext context;
  EXPECT_EQ(stub_->EstimateMono(&context, request, &response).error_code(),
            grpc::StatusCode::FAILED_PRECONDITION);
}

TEST_F(DepthServiceTest, PairNeedingMonoGoesThroughTheVfmPoolWithJointNormalisation) {
  ServerSetup setup;
  setup.needs_mono = true;
  StartServer(setup);
  StereoRequest request = PairRequest(32, 32, 5);
  for (auto o : {depth::v1::OUTPUT_DISPARITY, depth::v1::OUTPUT_MONO_LEFT,
                 depth::v1::OUTPUT_MONO_RIGHT, depth::v1::OUTPUT_SCALED_MONO_LEFT}) {
    request.mutable_options()->add_outputs(o);
  }
  StereoResponse response;
  ASSERT_TRUE(Stereo(request, &response).ok());
  const cv::Mat ml = MapOf(response.mono_left()), mr = MapOf(response.mono_right());
  double l_lo, l_hi, r_lo, r_hi;
  cv::minMaxLoc(ml, &l_lo, &l_hi);
  cv::minMaxLoc(mr, &r_lo, &r_hi);
  EXPECT_FLOAT_EQ(float(std::min(l_lo, r_lo)), 0.0f);
  EXPECT_FLOAT_EQ(float(std::max(l_hi, r_hi)), 1.0f);
  EXPECT_EQ(cv::norm(MapOf(response.scaled_mono_left()), ml * 4, cv::NORM_INF), 0.0);
  EXPECT_GT(response.timings().vfm_ms(), 0.0);
  EXPECT_EQ(response.vfm_model().engine(), "fake_mono");
  // Both views went through the VFM in one batch.
  absl::MutexLock lock(&mono_log_.mu);
  EXPECT_EQ(mono_log_.batch_sizes.back(), 2u);
}

TEST_F(DepthServiceTest, ClientMonoMapsSkipTheVfm) {
  ServerSetup setup;
  setup.needs_mono = true;
  StartServer(setup);
  StereoRequest request = PairRequest(16, 8, 2);
  std::vector<float> values(16 * 8, 0.5f);
  for (auto* map : {request.mutable_mono_left(), request.mutable_mono_right()}) {
    map->set_width(16);
    map->set_height(8);
    map->set_data(reinterpret_cast<const char*>(values.data()), values.size() * 4);
  }
  request.mutable_options()->add_outputs(depth::v1::OUTPUT_SCALED_MONO_RIGHT);
  const int vfm_items_before = mono_log_.items.load();
  StereoResponse response;
  ASSERT_TRUE(Stereo(request, &response).ok());
  EXPECT_FLOAT_EQ(MapOf(response.scaled_mono_right()).at<float>(3, 3), 2.0f);
  EXPECT_EQ(mono_log_.items.load(), vfm_items_before);
}

TEST_F(DepthServiceTest, BatchingIsObservableAndDoesNotChangeResults) {
  ServerSetup setup;
  setup.sgbm = true;
  setup.with_mono = false;
  setup.max_batch_size = 8;
  setup.max_queue_delay_us = 20000;
  StartServer(setup);
  std::vector<StereoResponse> batched(8), alone(8);
  std::vector<std::thread> clients;
  for (int i = 0; i < 8; ++i) {
    clients.emplace_back([&, i] { ASSERT_TRUE(Stereo(PairRequest(64, 48, 10 * i), &batched[i]).ok()); });
  }
  for (std::thread& t : clients) t.join();
  for (int i = 0; i < 8; ++i) ASSERT_TRUE(Stereo(PairRequest(64, 48, 10 * i), &alone[i]).ok());
  for (int i = 0; i < 8; ++i) {
    EXPECT_EQ(batched[i].disparity().data(), alone[i].disparity().data()) << i;
    EXPECT_EQ(batched[i].confidence().data(), alone[i].confidence().data()) << i;
  }
  // Mean batch size of the stereo pool over the concurrent phase (and the
  // sequential phase's batches of 1) must exceed 1; warm-up runs on each
  // worker's engine directly, outside the pool's batches.
  const std::string text = server_->metrics().Serialize();
  const std::optional<double> sum =
      depth::testing::MetricValue(text, "depth_batch_size_sum{pool=\"stereo\"}");
  const std::optional<double> count =
      depth::testing::MetricValue(text, "depth_batch_size_count{pool=\"stereo\"}");
  ASSERT_TRUE(sum && count) << text;
  EXPECT_EQ(*sum, 16.0);  // 8 + 8
  EXPECT_LT(*count, 16.0);
}

// With the worker held and room for one queued item, of the concurrent calls
// exactly one is queued (and answered once the worker is free) and the others
// are refused without waiting for the worker.
TEST_F(DepthServiceTest, FullQueueIsUnavailableRightAway) {
  ServerSetup setup;
  setup.max_queue = 1;
  StartServer(setup);
  std::thread busy = OccupyStereoWorker();
  constexpr int kCalls = 5;
  absl::Mutex mu;
  int answered = 0, ok = 0, unavailable = 0;
  std::vector<std::thread> clients;
  for (int i = 0; i < kCalls; ++i) {
    clients.emplace_back([&] {
      StereoResponse response;
      grpc::Status s = Stereo(PairRequest(16, 16, 2), &response);
      if (s.error_code() == grpc::StatusCode::UNAVAILABLE) {
        EXPECT_NE(s.error_message().find("queue full"), std::string::npos) << s.error_message();
      }
      absl::MutexLock lock(&mu);
      ++answered;
      ok += s.ok();
      unavailable += s.error_code() == grpc::StatusCode::UNAVAILABLE;
    });
  }
  {
    absl::MutexLock lock(&mu);
    const auto refusals_answered = [&] { return answered == kCalls - 1; };
    mu.Await(absl::Condition(&refusals_answered));
    EXPECT_EQ(unavailable, kCalls - 1);
  }
  stereo_log_.gate.Open();
  for (std::thread& t : clients) t.join();
  busy.join();
  EXPECT_EQ(ok, 1);
  EXPECT_EQ(unavailable, kCalls - 1);
}

// The queued call's deadline passes on the server's (fake) clock, which
// gRPC's deadline is read on, so no real time has to pass.
TEST_F(DepthServiceTest, DeadlineExpiringInQueueIsNeverComputed) {
  ServerSetup setup;
  setup.max_queue = 1;
  setup.fake_clock = true;
  StartServer(setup);
  const int items_before = stereo_log_.items.load();
  std::thread busy = OccupyStereoWorker();
  QueuedCall queued(stub_.get());
  EXPECT_NE(queued.refusal().error_message().find("queue full"), std::string::npos)
      << queued.refusal().error_message();
  clock_.Advance(absl::Minutes(2));  // past its 60 s
  stereo_log_.gate.Open();
  const grpc::Status s = queued.Answer();
  EXPECT_EQ(s.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
  EXPECT_NE(s.error_message().find("deadline passed while queued"), std::string::npos)
      << s.error_message();
  busy.join();
  AwaitStereoQueueDrained();
  // The busy call and the last one.
  EXPECT_EQ(stereo_log_.items.load(), items_before + 2);
}

// gRPC hands the client's cancellation to the server's side of the call on
// its own threads, and nothing the server sends tells the test when that is
// done (opening the gate right after a round trip computed the cancelled call
// in about 2% of runs): the test waits for the server's reactor to learn of
// it, then opens the gate.
TEST_F(DepthServiceTest, CancelledCallIsNeverComputed) {
  ServerSetup setup;
  setup.max_queue = 1;
  StartServer(setup);
  const int items_before = stereo_log_.items.load();
  std::thread busy = OccupyStereoWorker();
  QueuedCall queued(stub_.get());
  EXPECT_NE(queued.refusal().error_message().find("queue full"), std::string::npos)
      << queued.refusal().error_message();
  queued.context().TryCancel();
  EXPECT_EQ(queued.Answer().error_code(), grpc::StatusCode::CANCELLED);
  ASSERT_TRUE(events_.AwaitCancelled(1));
  stereo_log_.gate.Open();
  busy.join();
  // Its client has its answer already, so nothing says when the worker has
  // popped it; Shutdown returns only once the queue is empty (and a call sent
  // now could find it still full).
  server_->Shutdown(absl::Seconds(10));
  EXPECT_EQ(stereo_log_.items.load(), items_before + 1);  // the busy call only
}

// The caller of OccupyStereoWorker's call is its peer (no client id): a
// second call of it is refused at once, while a caller naming itself has a
// limit of its own.
TEST_F(DepthServiceTest, ACallerBeyondItsInflightLimitIsRefusedAndOthersAreServed) {
  ServerSetup setup;
  setup.max_inflight_per_client = 1;
  StartServer(setup);
  std::thread busy = OccupyStereoWorker();
  StereoResponse response;
  const grpc::Status refused = Stereo(PairRequest(16, 16, 5), &response);
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_NE(refused.error_message().find("peer:ipv4:127.0.0.1 "), std::string::npos)
      << refused.error_message();
  EXPECT_NE(refused.error_message().find("--max_inflight_per_client=1"), std::string::npos);
  std::thread other([this] {
    grpc::ClientContext context;
    context.set_deadline(absl::ToChronoTime(absl::Now() + absl::Seconds(60)));
    context.AddMetadata("depth-client-id", "robot-2");
    StereoResponse answer;
    const grpc::Status status = stub_->EstimateStereo(&context, PairRequest(16, 16, 6), &answer);
    EXPECT_TRUE(status.ok()) << status.error_message();
  });
  stereo_log_.gate.Open();
  busy.join();
  other.join();
  EXPECT_TRUE(Stereo(PairRequest(16, 16, 7), &response).ok());  // its slot came back
}

TEST_F(DepthServiceTest, TheRequestedPriorityLabelsRequestAndQueueWaitMetrics) {
  StartServer(ServerSetup{});
  StereoRequest request = PairRequest(16, 16, 1);
  request.mutable_options()->set_priority(depth::v1::PRIORITY_HIGH);
  StereoResponse response;
  ASSERT_TRUE(Stereo(request, &response).ok());
  request.mutable_options()->set_priority(depth::v1::PRIORITY_BACKGROUND);
  ASSERT_TRUE(Stereo(request, &response).ok());
  const std::string metrics = server_->metrics().Serialize();
  for (const char* line :
       {"depth_requests_total{code=\"OK\",model=\"default\",priority=\"high\","
        "rpc=\"EstimateStereo\"} 1",
        "depth_requests_total{code=\"OK\",model=\"default\",priority=\"background\","
        "rpc=\"EstimateStereo\"} 1",
        "depth_queue_wait_seconds_count{pool=\"stereo\",priority=\"high\"} 1",
        "depth_queue_wait_seconds_count{pool=\"stereo\",priority=\"background\"} 1"}) {
    EXPECT_NE(metrics.find(line), std::string::npos) << line << "\n" << metrics;
  }
}

TEST_F(DepthServiceTest, BadInputsAreInvalidArgumentNamingTheField) {
  ServerSetup setup;
  setup.max_pixels = 100000;
  StartServer(setup);
  struct Case {
    std::string name;
    std::function<void(StereoRequest*)> mutate;
    std::string field;
  };
  const std::vector<Case> cases = {
      {"size mismatch", [](StereoRequest* r) { SetRaw(RandomImage(20, 16, 1), r->mutable_right()); }, "right"},
      {"undecodable", [](StereoRequest* r) {
         r->mutable_left()->set_format(depth::v1::PIXEL_FORMAT_ENCODED);
         r->mutable_left()->set_data("\x89PNG\r\n\x1a\nbroken");
       }, "left.data"},
      {"zero size", [](StereoRequest* r) { r->mutable_left()->set_width(0); }, "left"},
      {"unknown priority", [](StereoRequest* r) {
         r->mutable_options()->set_priority(depth::v1::Priority(9));
       }, "options.priority"},
      {"over max_pixels", [](StereoRequest* r) {
         SetRaw(RandomImage(400, 300, 1), r->mutable_left());
         SetRaw(RandomImage(400, 300, 2), r->mutable_right());
       }, "max_pixels"},
      {"raw length", [](StereoRequest* r) { r->mutable_left()->mutable_data()->pop_back(); }, "left.data"},
      {"mono size", [](StereoRequest* r) {
         for (auto* m : {r->mutable_mono_left(), r->mutable_mono_right()}) {
           m->set_width(3);
           m->set_height(3);
           m->set_data(std::string(36, '\0'));
         }
       }, "mono_left"},
      {"one mono only", [](StereoRequest* r) {
         r->mutable_mono_left()->set_width(16);
       }, "mono_right"},
      {"iterations", [](StereoRequest* r) { r->mutable_options()->set_iterations(100000); }, "options.iterations"},
      {"unknown output", [](StereoRequest* r) {
         r->mutable_options()->add_outputs(static_cast<depth::v1::Output>(99));
       }, "options.outputs"},
      {"missing left", [](StereoRequest* r) { r->clear_left(); }, "left"},
  };
  for (const Case& c : cases) {
    StereoRequest request = PairRequest(16, 16, 1);
    c.mutate(&request);
    StereoResponse response;
    grpc::Status s = Stereo(request, &response);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << c.name;
    EXPECT_NE(s.error_message().find(c.field), std::string::npos)
        << c.name << ": " << s.error_message();
  }
  StereoResponse response;
  EXPECT_TRUE(Stereo(PairRequest(16, 16, 1), &response).ok());
}

// Runs a stream of `frames` frames, returning every response (stats last).
std::vector<StereoResponse> RunStream(depth::v1::DepthService::Stub* stub, int frames,
                                      depth::v1::FramePolicy policy, grpc::Status* status) {
  grpc::ClientContext context;
  auto stream = stub->StreamStereo(&context);
  std::vector<StereoResponse> responses;
  std::thread reader([&] {
    StereoResponse r;
    while (stream->Read(&r)) responses.push_back(r);
  });
  for (int i = 0; i < frames; ++i) {
    StereoRequest request = PairRequest(24, 16, i, absl::StrCat("frame-", i));
    if (i == 0) request.mutable_options()->set_frame_policy(policy);
    if (!stream->Write(request)) break;
  }
  stream->WritesDone();
  reader.join();
  *status = stream->Finish();
  return responses;
}

TEST_F(DepthServiceTest, StreamAnswersThirtyFramesInOrderThenStats) {
  StartServer({});
  grpc::Status status;
  std::vector<StereoResponse> responses =
      RunStream(stub_.get(), 30, depth::v1::FRAME_POLICY_ALL, &status);
  ASSERT_TRUE(status.ok()) << status.error_message();
  ASSERT_EQ(responses.size(), 31u);
  for (int i = 0; i < 30; ++i) {
    EXPECT_EQ(responses[i].frame_index(), uint64_t(i));
    EXPECT_EQ(responses[i].tag(), absl::StrCat("frame-", i));
    EXPECT_FALSE(responses[i].dropped());
    EXPECT_EQ(responses[i].disparity().width(), 24u);
  }
  EXPECT_EQ(responses.back().stream_stats().frames(), 30u);
  EXPECT_EQ(responses.back().stream_stats().dropped(), 0u);
  EXPECT_GT(responses.back().stream_stats().mean_timings().total_ms(), 0.0);
}

// Frame 0 is held at the gate while the client writes the other 19 and
// half-closes. The window (8) lets the server read frames 1..7 before frame 0
// is answered; LATEST keeps one frame computing and one waiting, so each of
// them replaces the one before, answered dropped: 1..6 are dropped and 7 is
// computed next (frame 8 is read only once frame 0's answer is written, after
// 7 was submitted). What follows depends on timing, but the newest frame is
// always computed.
//
// The answers of 1..6 wait behind frame 0, so nothing the stream returns can
// tell the test that the server has read them: the dropped frames the server
// reports to its observer are the only sign, and the test waits for them
// before opening the gate. Opening without it, about 0.4% of runs had read
// too little to drop any.
TEST_F(DepthServiceTest, LatestPolicyDropsStaleFramesWithoutReordering) {
  ServerSetup setup;
  setup.stream_window = 8;
  StartServer(setup);
  stereo_log_.gate.Close();
  grpc::ClientContext context;
  auto stream = stub_->StreamStereo(&context);
  std::vector<StereoResponse> responses;
  std::thread reader([&] {
    StereoResponse r;
    while (stream->Read(&r)) responses.push_back(r);
  });
  for (int i = 0; i < 20; ++i) {
    StereoRequest request = PairRequest(24, 16, i, absl::StrCat("frame-", i));
    if (i == 0) request.mutable_options()->set_frame_policy(depth::v1::FRAME_POLICY_LATEST);
    if (!stream->Write(request)) {
      ADD_FAILURE() << "frame " << i << " not written";
      break;
    }
    if (i == 0) stereo_log_.gate.AwaitArrivals(1);
  }
  stream->WritesDone();
  EXPECT_TRUE(events_.AwaitDropped(6));
  stereo_log_.gate.Open();
  reader.join();
  const grpc::Status status = stream->Finish();
  ASSERT_TRUE(status.ok()) << status.error_message();
  ASSERT_EQ(responses.size(), 21u);
  uint64_t dropped = 0;
  for (int i = 0; i < 20; ++i) {
    EXPECT_EQ(responses[i].frame_index(), uint64_t(i));
    EXPECT_EQ(responses[i].tag(), absl::StrCat("frame-", i));
    dropped += responses[i].dropped();
    EXPECT_EQ(responses[i].dropped(), !responses[i].has_disparity());
  }
  EXPECT_FALSE(responses[0].dropped());
  for (int i = 1; i <= 6; ++i) EXPECT_TRUE(responses[i].dropped()) << i;
  EXPECT_FALSE(responses[7].dropped());
  EXPECT_GT(dropped, 0u);
  EXPECT_FALSE(responses[19].dropped());  // the newest frame is always computed
  EXPECT_EQ(responses.back().stream_stats().dropped(), dropped);
}

// That the server's work stays bounded is a claim about time: the stream's
// deadline (2 s) is the span in which an unbounded server would go on
// computing the client's 40 frames. Counting after the server has shut down
// (its pools joined) sees everything it ever computed for the stream.
TEST_F(DepthServiceTest, AClientThatStopsReadingBoundsTheServersWork) {
  ServerSetup setup;
  setup.stream_window = 2;
  StartServer(setup);
  const int computed_before = stereo_log_.items.load();
  grpc::ClientContext context;
  context.set_deadline(absl::ToChronoTime(absl::Now() + absl::Seconds(2)));
  auto stream = stub_->StreamStereo(&context);
  // 512x512 float maps (2 MB per response) quickly fill HTTP/2 flow control.
  // Writes block once the server stops reading, until the deadline ends the
  // stream.
  for (int i = 0; i < 40; ++i) {
    if (!stream->Write(PairRequest(512, 512, i))) break;
  }
  EXPECT_EQ(stream->Finish().error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
  // Ending the stream frees it: the in-flight gauge returns to 0.
  ShutDownExpectingNoOpenStream();
  const int computed = stereo_log_.items.load() - computed_before;
  EXPECT_GE(computed, 1);
  // The window (2 unanswered frames) plus responses already handed to the
  // transport before it pushed back.
  EXPECT_LE(computed, 8);
}

TEST_F(DepthServiceTest, StreamWithChangingFrameSizeFails) {
  StartServer({});
  grpc::ClientContext context;
  auto stream = stub_->StreamStereo(&context);
  stream->Write(PairRequest(24, 16, 1));
  stream->Write(PairRequest(32, 16, 2));
  stream->WritesDone();
  StereoResponse r;
  while (stream->Read(&r)) {
  }
  grpc::Status s = stream->Finish();
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("frame 1"), std::string::npos);
}

TEST_F(DepthServiceTest, HealthServesAndInfoDescribesTheServer) {
  ServerSetup setup;
  setup.max_batch_size = 4;
  setup.max_queue_delay_us = 1500;
  StartServer(setup);
  auto health = grpc::health::v1::Health::NewStub(channel_);
  grpc::health::v1::HealthCheckRequest request;
  grpc::health::v1::HealthCheckResponse response;
  {
    grpc::ClientContext context;
    ASSERT_TRUE(health->Check(&context, request, &response).ok());
    EXPECT_EQ(response.status(), grpc::health::v1::HealthCheckResponse::SERVING);
  }
  request.set_service("depth.v1.DepthService");
  {
    grpc::ClientContext context;
    ASSERT_TRUE(health->Check(&context, request, &response).ok());
    EXPECT_EQ(response.status(), grpc::health::v1::HealthCheckResponse::SERVING);
  }
  depth::v1::ServerInfo info;
  grpc::ClientContext context;
  ASSERT_TRUE(stub_->GetServerInfo(&context, {}, &info).ok());
  EXPECT_EQ(info.stereo_model().engine(), "fake_stereo");
  EXPECT_EQ(info.vfm_model().engine(), "fake_mono");
  ASSERT_EQ(info.pools_size(), 2);
  EXPECT_EQ(info.pools(0).name(), "stereo");
  EXPECT_EQ(info.pools(0).max_batch_size(), 4u);
  EXPECT_EQ(info.pools(0).max_queue_delay_us(), 1500u);
}

// max_batch_size 0 is resolved from the engine's device: no batching off a GPU.
TEST_F(DepthServiceTest, AutomaticBatchSizeIsOneOffAGpu) {
  ServerSetup setup;
  setup.max_batch_size = 0;
  StartServer(setup);
  depth::v1::ServerInfo info;
  grpc::ClientContext context;
  ASSERT_TRUE(stub_->GetServerInfo(&context, {}, &info).ok());
  ASSERT_EQ(info.pools_size(), 2);
  EXPECT_EQ(info.pools(0).max_batch_size(), 1u);
  EXPECT_EQ(info.pools(1).max_batch_size(), 1u);
}

// The call is held in the worker until health has turned NOT_SERVING, the
// first thing Shutdown does, so it is still being computed while the server
// shuts down.
TEST_F(DepthServiceTest, ShutdownFinishesAcceptedCallsAndRefusesNewOnes) {
  StartServer({});
  std::thread in_flight = OccupyStereoWorker();
  auto health = grpc::health::v1::Health::NewStub(channel_);
  grpc::ClientContext watch_context;
  auto watch = health->Watch(&watch_context, {});
  grpc::health::v1::HealthCheckResponse health_status;
  EXPECT_TRUE(watch->Read(&health_status));
  EXPECT_EQ(health_status.status(), grpc::health::v1::HealthCheckResponse::SERVING);
  std::thread shutdown([this] { server_->Shutdown(absl::Seconds(10)); });
  EXPECT_TRUE(watch->Read(&health_status));
  EXPECT_EQ(health_status.status(), grpc::health::v1::HealthCheckResponse::NOT_SERVING);
  watch_context.TryCancel();
  watch->Finish();
  stereo_log_.gate.Open();
  in_flight.join();  // it asserts that the call succeeded
  shutdown.join();
  StereoResponse late;
  EXPECT_FALSE(Stereo(PairRequest(16, 16, 1), &late, absl::Seconds(2)).ok());
}

}  // namespace
}  // namespace depth::server
