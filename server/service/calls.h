// A request's way through the server, one copy shared by EstimateStereo,
// EstimateMono and every frame of StreamStereo:
//   1. refuse a call already cancelled or out of time, before any work;
//   2. decode it (codec/), with the latency budget turned into its deadline;
//   3. submit the job to the pipeline;
//   4. complete the response (full size, depth, points, encoding) and record
//      its metrics on the executor, never on a compute worker.
// gRPC-free: the service and the stream session pass what they know of the
// call (its start, deadline and cancellation).
//
// Blocking: Decode* block (decoding, rectification): call them on the
// executor. Submit* never block; on OK their `done` runs exactly once, on
// the executor; on an error nothing runs. Every pointer in CallEnvironment,
// and the response given to Submit*, must outlive the call.
#ifndef DEPTH_SERVER_SERVICE_CALLS_H_
#define DEPTH_SERVER_SERVICE_CALLS_H_

#include <cstdint>
#include <functional>
#include <string>

#include <opencv2/core/mat.hpp>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "depth/v1/depth_service.pb.h"
#include "server/base/clock.h"
#include "server/codec/responses.h"
#include "server/codec/stereo_request.h"
#include "server/models/model_repository.h"
#include "server/scheduling/depth_pipeline.h"
#include "server/scheduling/executor.h"
#include "server/service/callers.h"
#include "server/service/server_metrics.h"

namespace depth::server {

// The parts of the server every call uses. `pipeline`, `info` and `limits`
// are the answering model version's (ForModel) once a request named it.
struct CallEnvironment {
  DepthPipeline* pipeline = nullptr;
  Executor* executor = nullptr;
  ServerMetrics* metrics = nullptr;
  const depth::v1::ServerInfo* info = nullptr;
  const RequestLimits* limits = nullptr;
  const Clock* clock = nullptr;
  // The models requests name; null: `pipeline` answers every request that
  // names none (tests).
  const ModelRepository* models = nullptr;
  // The version the three above belong to, pinned while this lives (and so
  // for the whole call: completion holds a copy); null without `models`.
  ModelLease model;
};

// `env` for a request naming `model` (empty: the default model): the
// serving version, pinned. The repository's NOT_FOUND (naming the available
// models), UNAVAILABLE or FAILED_PRECONDITION; without a repository, NOT_FOUND
// for any name.
absl::StatusOr<CallEnvironment> ForModel(const CallEnvironment& env, absl::string_view model);

// The model label of a request's metrics: the answering model's name, ""
// before one is known.
std::string ModelLabel(const CallEnvironment& env);

// A call as it arrived.
struct CallStart {
  absl::Time start;  // on the environment's clock
  // The transport's deadline for the call (a stream's bounds every frame).
  absl::Time deadline = absl::InfiniteFuture();
  // True once the caller has gone; may be empty.
  std::function<bool()> is_cancelled;
  Caller caller;
  // The fair-share flow of its jobs: the caller's id for unary calls, one
  // of its own for each stream.
  std::string flow_id;
};

// The flow of a call's tasks on the executor, before its priority is
// checked: a class the call may not ask for counts as NORMAL until decoding
// refuses it.
Flow ExecutorFlow(const CallStart& call, int requested_priority);

// The deadline of a request started at `start`: the call's, tightened by a
// latency budget (0 = none).
absl::Time BudgetDeadline(const CallStart& call, uint32_t latency_budget_ms);

struct DecodedStereo {
  // job.deadline and job.input.deadline hold the budget deadline, and
  // job.is_cancelled the call's.
  PreparedStereo prepared;
  CallTimes times;
};

// CANCELLED or DEADLINE_EXCEEDED when the call is already over; else
// PrepareStereo's result (INVALID_ARGUMENT naming the field, ...), and
// AdmitPriority's for options.priority (the job's flow).
absl::StatusOr<DecodedStereo> DecodeStereo(const CallEnvironment& env,
                                           const depth::v1::StereoRequest& request,
                                           const depth::v1::StereoOptions& options,
                                           const CallStart& call);

// What a computed frame leaves for the next one of its stream (warm start).
struct ComputedState {
  cv::Mat disparity_low;  // the engine's state at the network's size
  float inference_scale = 1;
};

// Submits `decoded`; once computed, fills `response` (maps, timings,
// identities; the tag and frame fields are the caller's), records the
// stages' metrics and calls `done` with the status.
absl::Status SubmitStereo(const CallEnvironment& env, DecodedStereo decoded,
                          depth::v1::StereoResponse* response,
                          std::function<void(absl::Status, ComputedState)> done);

struct DecodedMono {
  MonoJob job;
  CallTimes times;
};

// As DecodeStereo, for PrepareMono.
absl::StatusOr<DecodedMono> DecodeMono(const CallEnvironment& env,
                                       const depth::v1::MonoRequest& request,
                                       const CallStart& call);

// As SubmitStereo: `response` gets the map in `request`'s encoding.
absl::Status SubmitMono(const CallEnvironment& env, DecodedMono decoded,
                        const depth::v1::MonoRequest& request,
                        depth::v1::MonoResponse* response,
                        std::function<void(absl::Status)> done);

}  // namespace depth::server

#endif  // DEPTH_SERVER_SERVICE_CALLS_H_
