// Events of the service's calls that no reply shows the client: that the
// server has learnt of a cancellation, that a stream dropped a frame. Tests
// order their steps by them instead of sleeping. Called on gRPC's and the
// executor's threads, sometimes under a stream's lock: an observer must not
// block or call into the service.
#ifndef DEPTH_SERVER_SERVICE_SERVICE_OBSERVER_H_
#define DEPTH_SERVER_SERVICE_SERVICE_OBSERVER_H_

#include "absl/strings/string_view.h"

namespace depth::server {

class ServiceObserver {
 public:
  virtual ~ServiceObserver() = default;
  // gRPC told the server that the client of a unary call `rpc` cancelled it.
  virtual void OnUnaryCancelled(absl::string_view rpc) {}
  // A stream answered a frame as dropped (LATEST policy).
  virtual void OnStreamFrameDropped() {}
};

}  // namespace depth::server

#endif  // DEPTH_SERVER_SERVICE_SERVICE_OBSERVER_H_
