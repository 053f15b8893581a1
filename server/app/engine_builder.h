// Builds the engines a DepthServerOptions names: SGBM or Stereo Anywhere
// (--stereo_engine, --stereo_weights) and the monocular model when weights
// are given (Depth Anything v2 in both conventions, or a TorchScript VFM),
// on the configured device and precision. The one place the server's
// configuration meets LibTorch; main.cc passes it as the server's
// EngineBuilder.
//
// Blocks while weights load. INVALID_ARGUMENT for contradictory options
// (naming the flags), NOT_FOUND / INTERNAL when a file is missing or does
// not load.
#ifndef DEPTH_SERVER_APP_ENGINE_BUILDER_H_
#define DEPTH_SERVER_APP_ENGINE_BUILDER_H_

#include "absl/status/statusor.h"
#include "server/app/depth_server.h"

namespace depth::server {

absl::StatusOr<PipelineEngines> BuildEngines(const DepthServerOptions& options,
                                             const EngineContext& context);

}  // namespace depth::server

#endif  // DEPTH_SERVER_APP_ENGINE_BUILDER_H_
