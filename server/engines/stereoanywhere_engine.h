// The neural stereo engine: native Stereo Anywhere on LibTorch. One loaded
// network is shared (read-only) by every worker instance. Gray pairs (both
// CV_8UC1 or CV_16UC1) take the network's 1-channel path; want_right_view
// runs the mirrored pairs in the same network batch (disparity_right and
// stereo_confidence); vol_downsample is passed through, INVALID_ARGUMENT when
// the size cannot take it, as for a gray image beside a colour one.
#ifndef DEPTH_SERVER_ENGINES_STEREOANYWHERE_ENGINE_H_
#define DEPTH_SERVER_ENGINES_STEREOANYWHERE_ENGINE_H_

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "server/base/clock.h"
#include "server/engine_api/engine.h"

namespace depth::server {

struct StereoAnywhereEngineOptions {
  // Official checkpoint (.pth or .safetensors).
  std::string weights;
  // See StereoAnywhereImpl::set_precision for what 16-bit autocast covers.
  ComputeOptions compute;
  // Times the iteration budget's stages against the requests' deadlines (the
  // server's clock); null = RealClock::Get(). Must outlive the factory.
  const Clock* clock = nullptr;
};

// NOT_FOUND when the file is missing, INTERNAL when it does not load.
absl::StatusOr<std::unique_ptr<StereoEngineFactory>> CreateStereoAnywhereEngine(
    const StereoAnywhereEngineOptions& options);

}  // namespace depth::server

#endif  // DEPTH_SERVER_ENGINES_STEREOANYWHERE_ENGINE_H_
