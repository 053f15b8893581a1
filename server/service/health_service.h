// The standard gRPC health protocol (grpc.health.v1.Health), in place of
// gRPC's default service so that Watch streams hold a slot of the server-wide
// cap (open_call_limit.h) like every other stream: beyond it Watch is refused
// with RESOURCE_EXHAUSTED. Check is never capped (a probe must get through a
// full server). The overall status ("") and the DepthService's move together.
// Thread-safe; reactions never block.
#ifndef DEPTH_SERVER_SERVICE_HEALTH_SERVICE_H_
#define DEPTH_SERVER_SERVICE_HEALTH_SERVICE_H_

#include <string>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_set.h"
#include "absl/synchronization/mutex.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "server/service/open_call_limit.h"

namespace depth::server {

class HealthService final : public grpc::health::v1::Health::CallbackService {
 public:
  // Answers for "" and `service_name`; NOT_SERVING until SetServing(true).
  // `open_calls` (null: no cap) must outlive the service.
  HealthService(std::string service_name, OpenCallLimit* open_calls);
  ~HealthService() override;

  void SetServing(bool serving);
  // NOT_SERVING for good, and every Watch is finished (before the gRPC
  // server's Shutdown, which would otherwise wait for them).
  void Shutdown();

  grpc::ServerUnaryReactor* Check(grpc::CallbackServerContext* context,
                                  const grpc::health::v1::HealthCheckRequest* request,
                                  grpc::health::v1::HealthCheckResponse* response) override;
  grpc::ServerWriteReactor<grpc::health::v1::HealthCheckResponse>* Watch(
      grpc::CallbackServerContext* context,
      const grpc::health::v1::HealthCheckRequest* request) override;

 private:
  class WatchReactor;
  using Status = grpc::health::v1::HealthCheckResponse::ServingStatus;
  Status StatusOf(const std::string& service) const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void Remove(WatchReactor* watch);

  const std::string service_name_;
  OpenCallLimit* const open_calls_;
  mutable absl::Mutex mu_;
  bool serving_ ABSL_GUARDED_BY(mu_) = false;
  bool shut_down_ ABSL_GUARDED_BY(mu_) = false;
  absl::flat_hash_set<WatchReactor*> watches_ ABSL_GUARDED_BY(mu_);
  absl::CondVar watches_gone_;
};

}  // namespace depth::server

#endif  // DEPTH_SERVER_SERVICE_HEALTH_SERVICE_H_
