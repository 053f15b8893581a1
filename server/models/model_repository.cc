#include "server/models/model_repository.h"

#include <deque>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "server/models/model_config.h"

namespace depth::server {
namespace {

template <typename Map>
std::string JoinNames(const Map& models) {
  std::vector<std::string> names;
  for (const auto& [name, unused] : models) names.push_back(name);
  return names.empty() ? std::string("none") : absl::StrJoin(names, ", ");
}

std::string MiB(int64_t bytes) { return absl::StrCat((bytes + (1 << 20) - 1) >> 20, " MiB"); }

}  // namespace

absl::StatusOr<std::map<std::string, ModelSource>> ScanModelDirectory(
    const std::string& root, Fingerprinter& fingerprints) {
  namespace fs = std::filesystem;
  std::error_code error;
  fs::directory_iterator it(root, error);
  if (error) {
    return absl::UnavailableError(
        absl::StrCat("model repository ", root, ": cannot be listed (", error.message(), ")"));
  }
  std::map<std::string, ModelSource> models;
  for (const fs::directory_entry& entry : it) {
    const std::string name = entry.path().filename().string();
    if (name.empty() || name[0] == '.' || !entry.is_directory(error)) continue;
    const fs::path config_path = entry.path() / kModelConfigFile;
    if (!fs::is_regular_file(config_path, error)) continue;
    ModelSource source;
    source.name = name;
    std::ifstream in(config_path, std::ios::binary);
    std::stringstream text;
    text << in.rdbuf();
    if (!in) {
      source.error = absl::InternalError(absl::StrCat(config_path.string(), ": cannot be read"));
    } else if (absl::StatusOr<depth::v1::ModelConfig> config =
                   ParseModelConfig(text.str(), config_path.string());
               !config.ok()) {
      source.error = config.status();
    } else {
      source.config = ResolvePaths(*std::move(config), entry.path().string());
      absl::StatusOr<std::string> version =
          fingerprints.Version(text.str(), NamedFiles(source.config), &source.files_bytes);
      if (version.ok()) {
        source.version = *std::move(version);
      } else {
        source.error = version.status();
      }
    }
    models.emplace(name, std::move(source));
  }
  return models;
}

// Frees retired versions on a thread of its own, so that the last lease's
// holder (a compute worker, the executor) never waits for a pipeline to stop.
class ModelRepository::Retirer {
 public:
  Retirer() : thread_([this] { Run(); }) {}
  ~Retirer() {
    {
      absl::MutexLock lock(&mu_);
      stopping_ = true;
    }
    thread_.join();
  }

  ModelLease Adopt(std::unique_ptr<ModelVersion> version) {
    absl::MutexLock lock(&mu_);
    ++live_;
    bytes_ += version->files_bytes;
    return ModelLease(version.release(), [this](const ModelVersion* v) { Retire(v); });
  }
  void WaitAllFreed() {
    absl::MutexLock lock(&mu_);
    mu_.Await(absl::Condition(
        +[](int* live) { return *live == 0; }, &live_));
  }
  int live() const {
    absl::MutexLock lock(&mu_);
    return live_;
  }
  int64_t bytes() const {
    absl::MutexLock lock(&mu_);
    return bytes_;
  }

 private:
  void Retire(const ModelVersion* version) {
    absl::MutexLock lock(&mu_);
    to_free_.push_back(version);
  }
  void Run() {
    absl::MutexLock lock(&mu_);
    while (true) {
      mu_.Await(absl::Condition(this, &Retirer::HasWork));
      if (to_free_.empty()) return;  // stopping
      const ModelVersion* version = to_free_.front();
      to_free_.pop_front();
      const int64_t bytes = version->files_bytes;
      mu_.Unlock();
      delete version;  // drains and stops its pipeline
      mu_.Lock();
      --live_;
      bytes_ -= bytes;
    }
  }
  bool HasWork() const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    return !to_free_.empty() || stopping_;
  }

  mutable absl::Mutex mu_;
  std::deque<const ModelVersion*> to_free_ ABSL_GUARDED_BY(mu_);
  int live_ ABSL_GUARDED_BY(mu_) = 0;
  int64_t bytes_ ABSL_GUARDED_BY(mu_) = 0;
  bool stopping_ ABSL_GUARDED_BY(mu_) = false;
  std::thread thread_;
};

ModelRepository::ModelRepository(Options options)
    : options_(std::move(options)),
      clock_(options_.clock ? *options_.clock : RealClock::Get()),
      default_model_(options_.default_model),
      retirer_(std::make_shared<Retirer>()) {}

absl::StatusOr<std::unique_ptr<ModelRepository>> ModelRepository::Create(Options options) {
  if (!options.scan || !options.load) {
    return absl::InvalidArgumentError("ModelRepository::Options: scan and load are required");
  }
  if (options.poll_interval < absl::ZeroDuration()) {
    return absl::InvalidArgumentError("--model_poll_s must be >= 0");
  }
  std::unique_ptr<ModelRepository> repository(new ModelRepository(std::move(options)));
  if (absl::Status scanned = repository->Reload(true); !scanned.ok()) return scanned;
  {
    absl::MutexLock lock(&repository->mu_);
    const auto& models = repository->models_;
    std::string& name = repository->default_model_;
    if (name.empty()) {
      if (models.size() != 1) {
        return absl::InvalidArgumentError(
            models.empty() ? std::string("the model repository holds no model")
                           : absl::StrCat("--default_model: required, the repository holds ",
                                          models.size(), " models (", JoinNames(models), ")"));
      }
      name = models.begin()->first;
    }
    auto it = models.find(name);
    if (it == models.end()) {
      return absl::InvalidArgumentError(absl::StrCat(
          "--default_model: no model '", name, "' in the repository (", JoinNames(models), ")"));
    }
    if (it->second.serving == nullptr) {
      // The load's own code: a missing file stays NOT_FOUND, a bad flag
      // INVALID_ARGUMENT, as a server without a repository reported them.
      const absl::Status& failure = it->second.last_failure;
      return absl::Status(failure.ok() ? absl::StatusCode::kFailedPrecondition : failure.code(),
                          absl::StrCat("default model '", name, "' did not load: ",
                                       failure.ok() ? it->second.last_error : failure.message()));
    }
  }
  // The first poll counts from now, not from when the thread gets going.
  const absl::Time first_poll = repository->NextPoll();
  repository->poller_ = std::thread([r = repository.get(), first_poll] { r->PollLoop(first_poll); });
  return repository;
}

ModelRepository::~ModelRepository() {
  {
    absl::MutexLock lock(&mu_);
    stopping_ = true;
  }
  wake_.SignalAll();
  if (poller_.joinable()) poller_.join();
  std::vector<ModelLease> serving;
  {
    absl::MutexLock lock(&mu_);
    for (auto& [name, entry] : models_) serving.push_back(std::move(entry.serving));
    models_.clear();
  }
  serving.clear();
  retirer_->WaitAllFreed();
}

absl::StatusOr<ModelLease> ModelRepository::Acquire(absl::string_view name) const {
  if (name.empty()) name = default_model_;
  absl::MutexLock lock(&mu_);
  auto it = models_.find(std::string(name));
  if (it == models_.end()) {
    return absl::NotFoundError(
        absl::StrCat("model: no model '", name, "' (available: ", JoinNames(models_), ")"));
  }
  const Entry& entry = it->second;
  if (entry.serving != nullptr) return entry.serving;
  if (entry.loading || entry.failed_key.empty()) {
    return absl::UnavailableError(absl::StrCat("model '", name, "' is loading; retry shortly"));
  }
  return absl::FailedPreconditionError(
      absl::StrCat("model '", name, "' has no version loaded: ", entry.last_error));
}

absl::Status ModelRepository::Reload(bool retry_failed) {
  absl::MutexLock load_lock(&load_mu_);
  absl::StatusOr<std::map<std::string, ModelSource>> scanned = options_.scan();
  if (!scanned.ok()) {
    if (options_.on_scan_error) options_.on_scan_error(scanned.status());
    return scanned.status();
  }
  for (const auto& [name, source] : *scanned) LoadOne(source, retry_failed);
  // Removed models: their versions go once their calls are done.
  std::vector<ModelLease> removed;
  {
    absl::MutexLock lock(&mu_);
    for (auto it = models_.begin(); it != models_.end();) {
      if (scanned->count(it->first) == 0) {
        removed.push_back(std::move(it->second.serving));
        it = models_.erase(it);
      } else {
        ++it;
      }
    }
  }
  return absl::OkStatus();
}

void ModelRepository::LoadOne(const ModelSource& source, bool retry_failed) {
  const std::string key =
      source.error.ok() ? source.version : absl::StrCat("error:", source.error.ToString());
  {
    absl::MutexLock lock(&mu_);
    Entry& entry = models_[source.name];
    if (source.error.ok() && entry.serving != nullptr && entry.serving->version == source.version) {
      return;
    }
    if (!retry_failed && entry.failed_key == key) return;
    entry.loading = true;
  }
  const absl::Time start = clock_.Now();
  absl::Status status = source.error;
  const int64_t loaded_bytes = retirer_->bytes();
  if (status.ok() && options_.memory_budget_bytes > 0 &&
      loaded_bytes + source.files_bytes > options_.memory_budget_bytes) {
    status = absl::ResourceExhaustedError(absl::StrCat(
        "its files (", MiB(source.files_bytes), ") do not fit beside the ", MiB(loaded_bytes),
        " of the versions loaded in the memory budget of ", MiB(options_.memory_budget_bytes)));
  }
  LoadedModel loaded;
  if (status.ok()) {
    absl::StatusOr<LoadedModel> made = options_.load(source);
    if (made.ok() && made->pipeline == nullptr) {
      made = absl::InternalError("the loader made no pipeline");
    }
    if (made.ok()) {
      loaded = *std::move(made);
    } else {
      status = made.status();
    }
  }
  ModelLease replaced;
  {
    absl::MutexLock lock(&mu_);
    Entry& entry = models_[source.name];
    entry.loading = false;
    if (status.ok()) {
      auto version = std::make_unique<ModelVersion>();
      version->name = source.name;
      version->version = source.version;
      version->files_bytes = source.files_bytes;
      version->loaded = std::move(loaded);
      replaced = std::move(entry.serving);
      entry.serving = retirer_->Adopt(std::move(version));
      entry.failed_key.clear();
      entry.last_error.clear();
      entry.last_failure = absl::OkStatus();
    } else {
      entry.failed_key = key;
      entry.last_failure = status;
      entry.last_error = source.version.empty()
                             ? status.ToString()
                             : absl::StrCat("version ", source.version, ": ", status.ToString());
    }
  }
  // `replaced` goes with its last call.
  replaced.reset();
  if (options_.on_load) {
    options_.on_load(ModelLoadEvent{source.name, source.version, status, clock_.Now() - start});
  }
}

void ModelRepository::RequestReload() {
  absl::MutexLock lock(&mu_);
  reload_requested_ = true;
  wake_.Signal();
}

absl::Time ModelRepository::NextPoll() const {
  return options_.poll_interval > absl::ZeroDuration() ? clock_.Now() + options_.poll_interval
                                                       : absl::InfiniteFuture();
}

void ModelRepository::PollLoop(absl::Time next) {
  mu_.Lock();
  while (!stopping_) {
    if (reload_requested_ || clock_.Now() >= next) {
      const bool retry = reload_requested_;
      reload_requested_ = false;
      mu_.Unlock();
      Reload(retry).IgnoreError();  // on_scan_error has it
      mu_.Lock();
      next = NextPoll();
      continue;
    }
    clock_.WaitUntil(wake_, mu_, next);
  }
  mu_.Unlock();
}

std::vector<depth::v1::ModelStatus> ModelRepository::Statuses() const {
  std::vector<depth::v1::ModelStatus> statuses;
  absl::MutexLock lock(&mu_);
  for (const auto& [name, entry] : models_) {
    depth::v1::ModelStatus& status = statuses.emplace_back();
    status.set_name(name);
    status.set_last_error(entry.last_error);
    if (entry.serving != nullptr) {
      status.set_version(entry.serving->version);
      status.set_state(depth::v1::MODEL_STATE_READY);
      *status.mutable_stereo_model() = entry.serving->loaded.info.stereo_model();
      *status.mutable_vfm_model() = entry.serving->loaded.info.vfm_model();
    } else {
      status.set_state(entry.loading || entry.failed_key.empty() ? depth::v1::MODEL_STATE_LOADING
                                                                 : depth::v1::MODEL_STATE_FAILED);
    }
  }
  return statuses;
}

int ModelRepository::live_versions() const { return retirer_->live(); }
int64_t ModelRepository::live_bytes() const { return retirer_->bytes(); }

}  // namespace depth::server
