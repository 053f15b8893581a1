#include "server/models/model_repository.h"

#include <gtest/gtest.h>

#include <future>
#include <thread>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "tests/server/fake_engines.h"

namespace depth::server {
namespace {

// A scan the test edits: name -> (version, files_bytes, error).
class FakeModels {
 public:
  void Set(const std::string& name, const std::string& version, int64_t bytes = 0,
           absl::Status error = absl::OkStatus()) {
    absl::MutexLock lock(&mu_);
    ModelSource& source = models_[name];
    source.name = name;
    source.version = error.ok() ? version : "";
    source.files_bytes = bytes;
    source.error = std::move(error);
    // The loader fails versions named "corrupt...".
    source.config.set_stereo_weights(version);
  }
  void Remove(const std::string& name) {
    absl::MutexLock lock(&mu_);
    models_.erase(name);
  }
  absl::StatusOr<std::map<std::string, ModelSource>> Scan() {
    absl::MutexLock lock(&mu_);
    ++scans_;
    return models_;
  }
  int scans() {
    absl::MutexLock lock(&mu_);
    return scans_;
  }

 private:
  absl::Mutex mu_;
  std::map<std::string, ModelSource> models_ ABSL_GUARDED_BY(mu_);
  int scans_ ABSL_GUARDED_BY(mu_) = 0;
};

class ModelRepositoryTest : public ::testing::Test {
 protected:
  ModelRepository::Options Options() {
    ModelRepository::Options options;
    options.scan = [this] { return models_.Scan(); };
    options.load = [this](const ModelSource& source) -> absl::StatusOr<LoadedModel> {
      ++loads_;
      if (absl::StartsWith(source.config.stereo_weights(), "corrupt")) {
        return absl::InternalError(absl::StrCat(source.config.stereo_weights(), ": bad zip"));
      }
      PipelineEngines engines;
      engines.stereo = std::make_unique<testing::FakeStereoFactory>(&log_, false);
      auto pipeline = DepthPipeline::Create(PipelineOptions{}, std::move(engines), nullptr);
      if (!pipeline.ok()) return pipeline.status();
      LoadedModel loaded;
      loaded.pipeline = *std::move(pipeline);
      loaded.info.mutable_stereo_model()->set_name(source.name);
      loaded.info.mutable_stereo_model()->set_version(source.version);
      return loaded;
    };
    options.clock = &clock_;
    options.on_load = [this](const ModelLoadEvent& event) {
      absl::MutexLock lock(&events_mu_);
      events_.push_back(event);
    };
    return options;
  }
  std::vector<ModelLoadEvent> Events() {
    absl::MutexLock lock(&events_mu_);
    return events_;
  }
  // The retirer frees versions on its own thread: wait (bounded) for it.
  static bool AwaitLive(const ModelRepository& repository, int live) {
    for (int i = 0; i < 5000 && repository.live_versions() != live; ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    return repository.live_versions() == live;
  }
  static depth::v1::ModelStatus StatusOf(const ModelRepository& repository,
                                         const std::string& name) {
    for (const depth::v1::ModelStatus& status : repository.Statuses()) {
      if (status.name() == name) return status;
    }
    return {};
  }

  FakeClock clock_;
  testing::FakeEngineLog log_;
  FakeModels models_;
  std::atomic<int> loads_{0};
  absl::Mutex events_mu_;
  std::vector<ModelLoadEvent> events_ ABSL_GUARDED_BY(events_mu_);
};

TEST_F(ModelRepositoryTest, AnswersByNameAndTheDefaultForNoName) {
  models_.Set("fast", "f1");
  models_.Set("sa", "s1");
  ModelRepository::Options options = Options();
  options.default_model = "sa";
  auto repository = ModelRepository::Create(options);
  ASSERT_TRUE(repository.ok()) << repository.status();
  EXPECT_EQ((*(*repository)->Acquire("fast"))->version, "f1");
  EXPECT_EQ((*(*repository)->Acquire(""))->name, "sa");
  absl::StatusOr<ModelLease> unknown = (*repository)->Acquire("big");
  EXPECT_EQ(unknown.status().code(), absl::StatusCode::kNotFound);
  EXPECT_NE(unknown.status().message().find("available: fast, sa"), std::string::npos)
      << unknown.status();
  EXPECT_EQ(StatusOf(**repository, "sa").state(), depth::v1::MODEL_STATE_READY);
  EXPECT_EQ(StatusOf(**repository, "sa").stereo_model().version(), "s1");
}

TEST_F(ModelRepositoryTest, TheDefaultModelMustBeClear) {
  models_.Set("only", "o1");
  auto single = ModelRepository::Create(Options());
  ASSERT_TRUE(single.ok()) << single.status();
  EXPECT_EQ((*single)->default_model(), "only");
  single->reset();

  models_.Set("other", "x1");
  absl::StatusOr<std::unique_ptr<ModelRepository>> two = ModelRepository::Create(Options());
  ASSERT_EQ(two.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(two.status().message().find("--default_model"), std::string::npos);
  EXPECT_NE(two.status().message().find("only, other"), std::string::npos) << two.status();

  ModelRepository::Options absent = Options();
  absent.default_model = "nope";
  EXPECT_EQ(ModelRepository::Create(absent).status().code(), absl::StatusCode::kInvalidArgument);

  models_.Set("bad", "corrupt1");
  ModelRepository::Options failing = Options();
  failing.default_model = "bad";
  absl::StatusOr<std::unique_ptr<ModelRepository>> failed = ModelRepository::Create(failing);
  EXPECT_NE(failed.status().message().find("bad zip"), std::string::npos) << failed.status();
}

TEST_F(ModelRepositoryTest, ASwapKeepsTheOldVersionForItsCallsAndFreesItAfterTheLast) {
  models_.Set("sa", "v1");
  auto repository = ModelRepository::Create(Options());
  ASSERT_TRUE(repository.ok()) << repository.status();
  ModelRepository& models = **repository;
  ModelLease in_flight = *models.Acquire("sa");
  models_.Set("sa", "v2");
  ASSERT_TRUE(models.Reload(false).ok());
  // New calls get v2 while the call on v1 still computes on it.
  EXPECT_EQ((*models.Acquire("sa"))->version, "v2");
  EXPECT_EQ(in_flight->version, "v1");
  EXPECT_EQ(models.live_versions(), 2);
  std::promise<absl::Status> done;
  StereoJob job;
  job.input.left_rgb = cv::Mat(8, 8, CV_8UC3, cv::Scalar(80, 80, 80));
  job.input.right_rgb = job.input.left_rgb.clone();
  ASSERT_TRUE(in_flight->loaded.pipeline
                  ->SubmitStereo(std::move(job),
                                 [&done](absl::StatusOr<StereoJobResult> r) {
                                   done.set_value(r.status());
                                 })
                  .ok());
  EXPECT_TRUE(done.get_future().get().ok());
  in_flight.reset();
  EXPECT_TRUE(AwaitLive(models, 1));
  // Unchanged: nothing reloads.
  const int loads = loads_;
  ASSERT_TRUE(models.Reload(false).ok());
  EXPECT_EQ(loads_, loads);
}

TEST_F(ModelRepositoryTest, AFailedLoadKeepsTheServingVersionAndIsNotRetriedUntilItChanges) {
  models_.Set("sa", "v1");
  auto repository = ModelRepository::Create(Options());
  ASSERT_TRUE(repository.ok());
  ModelRepository& models = **repository;
  models_.Set("sa", "corrupt2");
  models.Reload(false).IgnoreError();
  EXPECT_EQ((*models.Acquire("sa"))->version, "v1");
  depth::v1::ModelStatus status = StatusOf(models, "sa");
  EXPECT_EQ(status.state(), depth::v1::MODEL_STATE_READY);
  EXPECT_EQ(status.version(), "v1");
  EXPECT_NE(status.last_error().find("version corrupt2: INTERNAL: corrupt2: bad zip"),
            std::string::npos)
      << status.last_error();
  const int loads = loads_;
  models.Reload(false).IgnoreError();
  EXPECT_EQ(loads_, loads) << "polling retried an unchanged failed version";
  models.Reload(true).IgnoreError();
  EXPECT_EQ(loads_, loads + 1) << "an explicit reload retries it";

  models_.Set("sa", "", 0, absl::NotFoundError("sa/none.pth: missing"));
  models.Reload(false).IgnoreError();
  EXPECT_NE(StatusOf(models, "sa").last_error().find("none.pth"), std::string::npos);
  models_.Set("sa", "v3");
  models.Reload(false).IgnoreError();
  EXPECT_EQ((*models.Acquire("sa"))->version, "v3");
  EXPECT_EQ(StatusOf(models, "sa").last_error(), "");

  const std::vector<ModelLoadEvent> events = Events();
  int failed = 0;
  for (const ModelLoadEvent& e : events) failed += e.status.ok() ? 0 : 1;
  EXPECT_EQ(failed, 3);
  EXPECT_EQ(events.size(), 5u);
}

TEST_F(ModelRepositoryTest, ALoadMustFitBesideEveryLoadedVersion) {
  models_.Set("sa", "v1", 600);
  ModelRepository::Options options = Options();
  options.memory_budget_bytes = 1000;
  auto repository = ModelRepository::Create(options);
  ASSERT_TRUE(repository.ok()) << repository.status();
  ModelRepository& models = **repository;
  models_.Set("sa", "v2", 600);
  models.Reload(false).IgnoreError();
  EXPECT_EQ((*models.Acquire("sa"))->version, "v1");
  const std::string error = StatusOf(models, "sa").last_error();
  EXPECT_NE(error.find("RESOURCE_EXHAUSTED"), std::string::npos) << error;
  EXPECT_NE(error.find("beside"), std::string::npos) << error;
  models_.Set("sa", "v3", 400);
  models.Reload(false).IgnoreError();
  EXPECT_EQ((*models.Acquire("sa"))->version, "v3");
  EXPECT_TRUE(AwaitLive(models, 1));
  EXPECT_EQ(models.live_bytes(), 400);
}

TEST_F(ModelRepositoryTest, NewModelsLoadAndRemovedOnesGoAfterTheirLastCall) {
  models_.Set("fast", "f1");
  ModelRepository::Options options = Options();
  options.default_model = "fast";
  auto repository = ModelRepository::Create(options);
  ASSERT_TRUE(repository.ok());
  ModelRepository& models = **repository;
  models_.Set("sa", "s1");
  ASSERT_TRUE(models.Reload(false).ok());
  ModelLease lease = *models.Acquire("sa");
  models_.Remove("sa");
  ASSERT_TRUE(models.Reload(false).ok());
  EXPECT_EQ(models.Acquire("sa").status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(models.live_versions(), 2);
  lease.reset();
  EXPECT_TRUE(AwaitLive(models, 1));
}

TEST_F(ModelRepositoryTest, PollingReloadsOnTheClockAndARequestReloadsAtOnce) {
  models_.Set("sa", "v1");
  ModelRepository::Options options = Options();
  options.poll_interval = absl::Seconds(30);
  auto repository = ModelRepository::Create(options);
  ASSERT_TRUE(repository.ok());
  ModelRepository& models = **repository;
  models_.Set("sa", "v2");
  const auto await_version = [&](const std::string& version) {
    for (int i = 0; i < 5000; ++i) {
      if ((*models.Acquire("sa"))->version == version) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    return false;
  };
  clock_.Advance(absl::Seconds(29));
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_EQ((*models.Acquire("sa"))->version, "v1") << "reloaded before the poll interval";
  clock_.Advance(absl::Seconds(1));
  EXPECT_TRUE(await_version("v2"));
  // A failed version is retried by an explicit request (SIGHUP) only.
  models_.Set("sa", "corrupt3");
  clock_.Advance(absl::Seconds(30));
  for (int i = 0; i < 5000 && StatusOf(models, "sa").last_error().empty(); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  const int loads = loads_;
  models_.Set("sa", "v4");
  models.RequestReload();
  EXPECT_TRUE(await_version("v4"));
  EXPECT_EQ(loads_, loads + 1);
}

}  // namespace
}  // namespace depth::server
