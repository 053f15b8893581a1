// Finishing responses from pipeline results: maps in the asked encodings,
// per-stage timings and the models' identities. Shared by the unary calls and
// the stream session; metrics stay with the service. Runs on the service's
// executor, never on a compute worker.
#ifndef DEPTH_SERVER_CODEC_RESPONSES_H_
#define DEPTH_SERVER_CODEC_RESPONSES_H_

#include "absl/status/status.h"
#include "absl/time/time.h"
#include "depth/v1/depth_service.pb.h"
#include "server/base/clock.h"
#include "server/codec/stereo_request.h"
#include "server/scheduling/depth_pipeline.h"

namespace depth::server {

// When a call started (on the server's clock) and how long decoding took.
struct CallTimes {
  absl::Time start;
  double decode_ms = 0;
};

// Brings `result` to the request's size (RestoreFullSize), then fills maps
// per `plan`, timings read on `clock`, identities (the VFM's only when it
// ran). INTERNAL naming the map when encoding fails.
absl::Status CompleteStereoResponse(StereoJobResult& result, const ResponsePlan& plan,
                                    const CallTimes& times, const depth::v1::ServerInfo& info,
                                    const Clock& clock, depth::v1::StereoResponse* response);

// The normalised map in `encoding`, its raw range, timings and the VFM's
// identity. INTERNAL naming the map when encoding fails, as for stereo.
absl::Status CompleteMonoResponse(const MonoJobResult& result, depth::v1::MapEncoding encoding,
                                  float png16_scale, const CallTimes& times,
                                  const depth::v1::ServerInfo& info, const Clock& clock,
                                  depth::v1::MonoResponse* response);

// sum += weight * t, field by field (every Timings field is a duration in ms).
void AddTimings(const depth::v1::Timings& t, double weight, depth::v1::Timings* sum);

}  // namespace depth::server

#endif  // DEPTH_SERVER_CODEC_RESPONSES_H_
