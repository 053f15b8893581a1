#include "server/app/engine_builder.h"

#include <memory>
#include <utility>

#include "server/engines/device_memory_guard.h"
#include "server/engines/sgbm_engine.h"
#include "server/engines/stereoanywhere_engine.h"
#include "server/engines/torch_mono_engine.h"

namespace depth::server {
namespace {

absl::StatusOr<std::unique_ptr<StereoEngineFactory>> BuildStereoEngine(
    const DepthServerOptions& options, const EngineContext& context) {
  StereoEngineKind engine = options.stereo_engine;
  if (engine == StereoEngineKind::kAuto) {
    engine = options.stereo_weights.empty() ? StereoEngineKind::kSgbm
                                            : StereoEngineKind::kStereoAnywhere;
  }
  if (engine == StereoEngineKind::kSgbm) {
    SgbmOptions sgbm;
    sgbm.max_disparity = options.sgbm_max_disparity;
    ServerMetrics* metrics = context.metrics;
    sgbm.on_cache_event = [metrics](CacheEvent e) { metrics->RecordCacheEvent("sgbm", e); };
    auto factory = SgbmEngineFactory::Create(sgbm);
    if (!factory.ok()) return factory.status();
    return std::unique_ptr<StereoEngineFactory>(std::move(*factory));
  }
  if (options.stereo_weights.empty()) {
    return absl::InvalidArgumentError("--stereo_engine=stereoanywhere needs --stereo_weights");
  }
  StereoAnywhereEngineOptions neural;
  neural.weights = options.stereo_weights;
  neural.compute = options.compute;
  neural.clock = context.clock;
  absl::StatusOr<std::unique_ptr<StereoEngineFactory>> factory = CreateStereoAnywhereEngine(neural);
  if (!factory.ok()) return factory.status();
  return GuardDeviceMemory(*std::move(factory));
}

}  // namespace

absl::StatusOr<PipelineEngines> BuildEngines(const DepthServerOptions& options,
                                             const EngineContext& context) {
  const TorchMonoOptions& vfm = options.vfm;
  if (!vfm.depth_anything_v2_weights.empty() && !vfm.torchscript_path.empty()) {
    return absl::InvalidArgumentError("give --vfm_weights or --vfm_torchscript, not both");
  }
  PipelineEngines engines;
  absl::StatusOr<std::unique_ptr<StereoEngineFactory>> stereo = BuildStereoEngine(options, context);
  if (!stereo.ok()) return stereo.status();
  engines.stereo = *std::move(stereo);
  if (vfm.depth_anything_v2_weights.empty() && vfm.torchscript_path.empty()) return engines;
  TorchMonoOptions mono = vfm;
  mono.compute = options.compute;
  absl::StatusOr<TorchMonoEngines> loaded = CreateTorchMonoEngines(mono);
  if (!loaded.ok()) return loaded.status();
  engines.vfm = GuardDeviceMemory(std::move(loaded->stereo_vfm));
  if (loaded->estimate_mono) engines.estimate_mono = GuardDeviceMemory(std::move(loaded->estimate_mono));
  return engines;
}

}  // namespace depth::server
