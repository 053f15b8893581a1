// Finishing responses from pipeline results: maps in the asked encodings,
// per-stage timings and the models' identities. Shared by the unary calls and
// the stream session; metrics stay with the service.
#ifndef DEPTH_SERVER_CODEC_RESPONSES_H_
#define DEPTH_SERVER_CODEC_RESPONSES_H_

#include "absl/status/status.h"
#include "absl/time/time.h"
#include "depth/v1/depth_service.pb.h"
#include "server/codec/stereo_request.h"
#include "server/scheduling/depth_pipeline.h"

namespace depth::server {

// When a call started and how long decoding took, for its timings.
struct CallTimes {
  absl::Time start;
  double decode_ms = 0;
};

// Maps per `plan`, timings, identities (the VFM's only when it ran).
// INTERNAL when encoding fails.
absl::Status CompleteStereoResponse(const StereoJobResult& result, const ResponsePlan& plan,
                                    const CallTimes& times, const depth::v1::ServerInfo& info,
                                    depth::v1::StereoResponse* response);

// The normalised map in `encoding`, its raw range, timings and the VFM's
// identity. INVALID_ARGUMENT for an unknown encoding.
absl::Status CompleteMonoResponse(const MonoJobResult& result, depth::v1::MapEncoding encoding,
                                  float png16_scale, const CallTimes& times,
                                  const depth::v1::ServerInfo& info,
                                  depth::v1::MonoResponse* response);

}  // namespace depth::server

#endif  // DEPTH_SERVER_CODEC_RESPONSES_H_
