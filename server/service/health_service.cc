#include "server/service/health_service.h"

#include <optional>
#include <utility>
#include <vector>

namespace depth::server {

using grpc::health::v1::HealthCheckRequest;
using grpc::health::v1::HealthCheckResponse;

// One Watch stream: writes the status it starts with and each change, one
// write at a time (a change during a write is sent after it, the latest
// only). Finishes once: cancelled, a failed write, or the service's Shutdown.
// Deletes itself in OnDone.
class HealthService::WatchReactor final : public grpc::ServerWriteReactor<HealthCheckResponse> {
 public:
  WatchReactor(HealthService* service, std::string name, OpenCallLimit::Slot slot)
      : service_(service), name_(std::move(name)), slot_(std::move(slot)) {}

  const std::string& name() const { return name_; }

  // Queues `status`; true when the caller must call StartPending (outside the
  // service's lock). The reactor stays alive until that write is done.
  bool Offer(Status status) {
    absl::MutexLock lock(&mu_);
    if (finishing_) return false;
    pending_ = status;
    if (writing_) return false;
    writing_ = true;
    return true;
  }
  // Finishes after the write in progress, if any; true when the caller must
  // call FinishNow.
  bool OfferFinish() {
    absl::MutexLock lock(&mu_);
    if (finishing_) return false;
    finishing_ = true;
    return !writing_;
  }
  void StartPending() {
    absl::MutexLock lock(&mu_);
    response_.set_status(*pending_);
    pending_.reset();
    StartWrite(&response_);
  }
  void FinishNow() { Finish(grpc::Status::OK); }

  void OnWriteDone(bool ok) override {
    bool finish = false;
    {
      absl::MutexLock lock(&mu_);
      writing_ = false;
      if (!ok) finishing_ = true;
      if (finishing_) {
        finish = true;
      } else if (pending_.has_value()) {
        writing_ = true;
        response_.set_status(*pending_);
        pending_.reset();
        StartWrite(&response_);
      }
    }
    if (finish) FinishNow();
  }
  void OnCancel() override {
    if (OfferFinish()) FinishNow();
  }
  void OnDone() override {
    service_->Remove(this);
    delete this;
  }

 private:
  HealthService* const service_;
  const std::string name_;
  OpenCallLimit::Slot slot_;
  absl::Mutex mu_;
  bool writing_ ABSL_GUARDED_BY(mu_) = false;
  bool finishing_ ABSL_GUARDED_BY(mu_) = false;
  std::optional<Status> pending_ ABSL_GUARDED_BY(mu_);
  HealthCheckResponse response_;
};

HealthService::HealthService(std::string service_name, OpenCallLimit* open_calls)
    : service_name_(std::move(service_name)), open_calls_(open_calls) {}

HealthService::~HealthService() {
  Shutdown();
  absl::MutexLock lock(&mu_);
  while (!watches_.empty()) watches_gone_.Wait(&mu_);
}

HealthService::Status HealthService::StatusOf(const std::string& service) const {
  if (service != "" && service != service_name_) return HealthCheckResponse::SERVICE_UNKNOWN;
  return serving_ && !shut_down_ ? HealthCheckResponse::SERVING : HealthCheckResponse::NOT_SERVING;
}

void HealthService::SetServing(bool serving) {
  std::vector<WatchReactor*> to_start;
  {
    absl::MutexLock lock(&mu_);
    if (shut_down_ || serving_ == serving) return;
    serving_ = serving;
    for (WatchReactor* watch : watches_) {
      if (watch->Offer(StatusOf(watch->name()))) to_start.push_back(watch);
    }
  }
  for (WatchReactor* watch : to_start) watch->StartPending();
}

void HealthService::Shutdown() {
  std::vector<WatchReactor*> to_start, to_finish;
  {
    absl::MutexLock lock(&mu_);
    if (shut_down_) return;
    shut_down_ = true;
    for (WatchReactor* watch : watches_) {
      if (watch->Offer(StatusOf(watch->name()))) to_start.push_back(watch);
      if (watch->OfferFinish()) to_finish.push_back(watch);
    }
  }
  // A watch whose NOT_SERVING write starts here finishes after it.
  for (WatchReactor* watch : to_start) watch->StartPending();
  for (WatchReactor* watch : to_finish) watch->FinishNow();
}

void HealthService::Remove(WatchReactor* watch) {
  absl::MutexLock lock(&mu_);
  watches_.erase(watch);
  if (watches_.empty()) watches_gone_.SignalAll();
}

grpc::ServerUnaryReactor* HealthService::Check(grpc::CallbackServerContext* context,
                                               const HealthCheckRequest* request,
                                               HealthCheckResponse* response) {
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  Status status;
  {
    absl::MutexLock lock(&mu_);
    status = StatusOf(request->service());
  }
  if (status == HealthCheckResponse::SERVICE_UNKNOWN) {
    reactor->Finish(grpc::Status(grpc::StatusCode::NOT_FOUND, "unknown service"));
  } else {
    response->set_status(status);
    reactor->Finish(grpc::Status::OK);
  }
  return reactor;
}

grpc::ServerWriteReactor<HealthCheckResponse>* HealthService::Watch(
    grpc::CallbackServerContext*, const HealthCheckRequest* request) {
  OpenCallLimit::Slot slot;
  absl::Status opened = absl::OkStatus();
  if (open_calls_ != nullptr) {
    absl::StatusOr<OpenCallLimit::Slot> acquired = open_calls_->Open();
    if (acquired.ok()) {
      slot = *std::move(acquired);
    } else {
      opened = acquired.status();
    }
  }
  auto* watch = new WatchReactor(this, request->service(), std::move(slot));
  bool start = false, finish = false;
  {
    absl::MutexLock lock(&mu_);
    watches_.insert(watch);
    if (opened.ok()) {
      start = watch->Offer(StatusOf(request->service()));
      // Shut down: the one status, then the end.
      if (shut_down_) finish = watch->OfferFinish();
    }
  }
  if (!opened.ok()) {
    watch->OfferFinish();
    watch->Finish(
        grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED, std::string(opened.message())));
  } else {
    if (start) watch->StartPending();
    if (finish) watch->FinishNow();
  }
  return watch;
}

}  // namespace depth::server
