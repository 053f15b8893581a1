#include "server/service/calls.h"

#include <algorithm>
#include <memory>
#include <utility>

#include "absl/strings/str_cat.h"
#include "server/codec/mono_request.h"

namespace depth::server {
namespace {

absl::Status CheckCallOpen(const CallEnvironment& env, const CallStart& call) {
  if (call.is_cancelled && call.is_cancelled()) {
    return absl::CancelledError("the call was cancelled before its request was decoded");
  }
  if (env.clock->Now() >= call.deadline) {
    return absl::DeadlineExceededError("the call's deadline passed before its request was decoded");
  }
  return absl::OkStatus();
}

// `done` moved onto the executor: the pipeline calls back on a compute
// worker, which must only hand the result over.
template <typename Result>
std::function<void(absl::StatusOr<Result>)> OnExecutor(
    Executor* executor, Flow flow, std::function<void(absl::StatusOr<Result>)> done) {
  return [executor, flow = std::move(flow), done = std::move(done)](absl::StatusOr<Result> result) {
    executor->Schedule([done, result = std::move(result)]() mutable { done(std::move(result)); },
                       flow);
  };
}

}  // namespace

absl::StatusOr<CallEnvironment> ForModel(const CallEnvironment& env, absl::string_view model) {
  if (env.models == nullptr) {
    if (model.empty()) return env;
    return absl::NotFoundError(
        absl::StrCat("model: no model '", model, "' (this server has no model repository)"));
  }
  absl::StatusOr<ModelLease> lease = env.models->Acquire(model);
  if (!lease.ok()) return lease.status();
  CallEnvironment answering = env;
  answering.pipeline = (*lease)->loaded.pipeline.get();
  answering.info = &(*lease)->loaded.info;
  answering.limits = &(*lease)->loaded.limits;
  answering.model = *std::move(lease);
  return answering;
}

std::string ModelLabel(const CallEnvironment& env) {
  return env.model != nullptr ? env.model->name : std::string();
}

Flow ExecutorFlow(const CallStart& call, int requested_priority) {
  return Flow{call.flow_id,
              AdmitPriority(call.caller, requested_priority, "").value_or(Priority::kNormal),
              call.caller.weight};
}

absl::Time BudgetDeadline(const CallStart& call, uint32_t latency_budget_ms) {
  if (latency_budget_ms == 0) return call.deadline;
  return std::min(call.deadline, call.start + absl::Milliseconds(latency_budget_ms));
}

absl::StatusOr<DecodedStereo> DecodeStereo(const CallEnvironment& env,
                                           const depth::v1::StereoRequest& request,
                                           const depth::v1::StereoOptions& options,
                                           const CallStart& call) {
  if (absl::Status open = CheckCallOpen(env, call); !open.ok()) return open;
  absl::StatusOr<Priority> priority =
      AdmitPriority(call.caller, options.priority(), "options.priority");
  if (!priority.ok()) return priority.status();
  absl::StatusOr<PreparedStereo> prepared = PrepareStereo(
      request, options, *env.limits, [&env, &call] { return CheckCallOpen(env, call); });
  if (!prepared.ok()) return prepared.status();
  DecodedStereo decoded{*std::move(prepared), CallTimes{call.start, 0}};
  decoded.times.decode_ms = MillisSince(*env.clock, call.start);
  StereoJob& job = decoded.prepared.job;
  job.deadline = job.input.deadline = BudgetDeadline(call, options.latency_budget_ms());
  job.is_cancelled = call.is_cancelled;
  job.flow = Flow{call.flow_id, *priority, call.caller.weight};
  return decoded;
}

absl::Status SubmitStereo(const CallEnvironment& env, DecodedStereo decoded,
                          depth::v1::StereoResponse* response,
                          std::function<void(absl::Status, ComputedState)> done) {
  // The job moves into the pipeline; the plan and times stay for completion.
  StereoJob job = std::move(decoded.prepared.job);
  Flow flow = job.flow;
  std::function<void(absl::StatusOr<StereoJobResult>)> complete =
      [env, plan = std::move(decoded.prepared.plan), times = decoded.times, response,
       done = std::move(done)](absl::StatusOr<StereoJobResult> result) {
        ComputedState state;
        absl::Status status = result.status();
        if (result.ok()) {
          status = CompleteStereoResponse(*result, plan, times, *env.info, *env.clock, response);
          state = {result->output.disparity_low, result->inference_scale};
        }
        if (status.ok()) env.metrics->RecordStereoCall(response->timings(), *result);
        done(std::move(status), std::move(state));
      };
  return env.pipeline->SubmitStereo(
      std::move(job), OnExecutor(env.executor, std::move(flow), std::move(complete)));
}

absl::StatusOr<DecodedMono> DecodeMono(const CallEnvironment& env,
                                       const depth::v1::MonoRequest& request,
                                       const CallStart& call) {
  if (absl::Status open = CheckCallOpen(env, call); !open.ok()) return open;
  absl::StatusOr<Priority> priority = AdmitPriority(call.caller, request.priority(), "priority");
  if (!priority.ok()) return priority.status();
  absl::StatusOr<cv::Mat> image = PrepareMono(request, *env.limits);
  if (!image.ok()) return image.status();
  return DecodedMono{
      MonoJob{*std::move(image), call.deadline, call.is_cancelled,
              Flow{call.flow_id, *priority, call.caller.weight}},
      CallTimes{call.start, MillisSince(*env.clock, call.start)}};
}

absl::Status SubmitMono(const CallEnvironment& env, DecodedMono decoded,
                        const depth::v1::MonoRequest& request,
                        depth::v1::MonoResponse* response,
                        std::function<void(absl::Status)> done) {
  std::function<void(absl::StatusOr<MonoJobResult>)> complete =
      [env, encoding = request.encoding(), png16_scale = request.png16_scale(),
       times = decoded.times, response,
       done = std::move(done)](absl::StatusOr<MonoJobResult> result) {
        absl::Status status = result.status();
        if (result.ok()) {
          status = CompleteMonoResponse(*result, encoding, png16_scale, times, *env.info,
                                        *env.clock, response);
          env.metrics->RecordStage("vfm", result->vfm_ms / 1e3);
        }
        done(std::move(status));
      };
  Flow flow = decoded.job.flow;
  return env.pipeline->SubmitMono(std::move(decoded.job),
                                  OnExecutor(env.executor, std::move(flow), std::move(complete)));
}

}  // namespace depth::server
