// The models a server answers with, by name, each serving one version at a
// time and reloaded without a restart (Triton's model repository, made safe
// for streams). A scan (ScanModelDirectory, or the fixed model of the
// server's flags) says which models exist now and their versions; the
// repository loads what is new or changed, beside the version serving, and
// swaps it in once loaded and warm; it unloads removed models.
//
// Leases: Acquire hands out the serving version of a model, pinned for as
// long as the lease lives, so a call holds one for its whole way through the
// server and finishes on the version it started on. A replaced or removed
// version is freed (its pipeline drained and stopped) on the repository's
// own thread once its last lease is gone, never on the caller's.
//
// A load that fails (scan error, missing or corrupted file, the loader's
// error, or its files not fitting the memory budget beside every version
// still loaded) leaves the serving version in place and becomes the model's
// last_error. Polling does not retry a failed version until it changes;
// Reload(true) (SIGHUP) retries it.
//
// Ownership and threads: the repository owns the versions; leases must be
// released before it is destroyed (its destructor waits for them). Loads
// run one at a time, on the poll thread (Reload from another thread blocks
// until its turn); Acquire and Statuses never wait for a load. Thread-safe.
#ifndef DEPTH_SERVER_MODELS_MODEL_REPOSITORY_H_
#define DEPTH_SERVER_MODELS_MODEL_REPOSITORY_H_

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "depth/v1/depth_service.pb.h"
#include "depth/v1/model_config.pb.h"
#include "server/base/clock.h"
#include "server/codec/stereo_request.h"
#include "server/models/fingerprint.h"
#include "server/scheduling/depth_pipeline.h"

namespace depth::server {

// One model as a scan finds it.
struct ModelSource {
  std::string name;
  // Its configuration, paths absolute; unused for the flags' model.
  depth::v1::ModelConfig config;
  // The server's flags define it (no model.pbtxt).
  bool from_flags = false;
  // The fingerprint (fingerprint.h); empty when `error` is set.
  std::string version;
  // The named files' total size: what loading it adds to memory.
  int64_t files_bytes = 0;
  // A scan error (bad model.pbtxt, missing file): loading fails with it.
  absl::Status error;
};

// Every model there is now, by name; an error (the repository's folder
// unreadable) changes nothing.
using ModelScan = std::function<absl::StatusOr<std::map<std::string, ModelSource>>()>;

// The models of a repository folder: each subfolder holding a model.pbtxt
// (others, and hidden ones such as a Kubernetes volume's ..data, are not
// models). `fingerprints` must outlive the scan.
absl::StatusOr<std::map<std::string, ModelSource>> ScanModelDirectory(const std::string& root,
                                                      Fingerprinter& fingerprints);

// A loaded version, as the loader makes it.
struct LoadedModel {
  std::unique_ptr<DepthPipeline> pipeline;
  // What responses and GetServerInfo report of it (identities with the
  // model's name and version, limits, pools).
  depth::v1::ServerInfo info;
  // Its requests' defaults (iterations, vol_downsample) and limits.
  RequestLimits limits;
};

// Loads and warms up one version of `source` (source.error is OK); blocks.
using ModelLoader = std::function<absl::StatusOr<LoadedModel>(const ModelSource& source)>;

// A serving (or retired, still finishing calls) version.
struct ModelVersion {
  std::string name;
  std::string version;
  int64_t files_bytes = 0;
  LoadedModel loaded;
};
using ModelLease = std::shared_ptr<const ModelVersion>;

// A finished load, for metrics and logs.
struct ModelLoadEvent {
  std::string name;
  std::string version;  // empty when the scan could not tell it
  absl::Status status;
  absl::Duration load_time;  // on the repository's clock
};

class ModelRepository {
 public:
  struct Options {
    // Required.
    ModelScan scan;
    ModelLoader load;
    // The model of requests naming none; empty: the only model (Create
    // fails naming the choices when there are several).
    std::string default_model;
    // Rescans this often; zero: only on Reload / RequestReload.
    absl::Duration poll_interval = absl::ZeroDuration();
    // A load is refused when its files do not fit in this many bytes beside
    // the files of every version loaded (serving or finishing); <= 0: no
    // limit.
    int64_t memory_budget_bytes = 0;
    // Polling and load times read it; null = RealClock::Get().
    const Clock* clock = nullptr;
    // Told of each finished load (on the loading thread); may be empty.
    std::function<void(const ModelLoadEvent&)> on_load;
    // Told of a scan that failed (nothing changed); may be empty.
    std::function<void(const absl::Status&)> on_scan_error;
  };

  // Scans and loads every model; INVALID_ARGUMENT without scan or load, or
  // when the default model is ambiguous, absent or fails to load (with its
  // error). Other models that fail start FAILED.
  static absl::StatusOr<std::unique_ptr<ModelRepository>> Create(Options options);
  ~ModelRepository();

  // The serving version of `name` (empty: the default model). NOT_FOUND
  // naming the available models for an unknown one; UNAVAILABLE while its
  // first version loads; FAILED_PRECONDITION with its error when none loaded.
  absl::StatusOr<ModelLease> Acquire(absl::string_view name) const;

  // Rescans and loads what changed now, blocking; `retry_failed` also
  // retries versions that failed before. The scan's error, if any.
  absl::Status Reload(bool retry_failed);
  // The poll thread reloads (retrying failed versions) at once; returns at
  // once (a signal handler's thread may call it).
  void RequestReload();

  std::vector<depth::v1::ModelStatus> Statuses() const;
  const std::string& default_model() const { return default_model_; }
  // Versions alive (serving, or finishing calls), and their files' bytes.
  int live_versions() const;
  int64_t live_bytes() const;

 private:
  struct Entry {
    ModelLease serving;
    // The version (or scan error) last attempted and failed: not retried by
    // polling until the scan reports another.
    std::string failed_key;
    std::string last_error;
    // That load's own status (last_error is its text for ModelStatus).
    absl::Status last_failure;
    bool loading = false;
  };
  class Retirer;

  explicit ModelRepository(Options options);
  void LoadOne(const ModelSource& source, bool retry_failed);
  absl::Time NextPoll() const;
  void PollLoop(absl::Time first_poll);
  ModelLease Publish(const ModelSource& source, LoadedModel loaded);

  const Options options_;
  const Clock& clock_;
  std::string default_model_;
  std::shared_ptr<Retirer> retirer_;
  // Held by the load in progress: loads run one at a time.
  absl::Mutex load_mu_ ABSL_ACQUIRED_BEFORE(mu_);
  mutable absl::Mutex mu_;
  std::map<std::string, Entry> models_ ABSL_GUARDED_BY(mu_);
  bool reload_requested_ ABSL_GUARDED_BY(mu_) = false;
  bool stopping_ ABSL_GUARDED_BY(mu_) = false;
  absl::CondVar wake_;
  std::thread poller_;
};

}  // namespace depth::server

#endif  // DEPTH_SERVER_MODELS_MODEL_REPOSITORY_H_
