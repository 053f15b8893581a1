// EngineBuilders for in-process servers in tests: fakes and the embedded
// engine, without LibTorch.
#ifndef DEPTH_TESTS_SERVER_TEST_ENGINES_H_
#define DEPTH_TESTS_SERVER_TEST_ENGINES_H_

#include <functional>
#include <memory>
#include <utility>

#include "server/app/depth_server.h"
#include "server/engines/sgbm_engine.h"

namespace depth::server::testing {

// A builder of whatever `make` makes, for any options.
inline EngineBuilder BuildWith(std::function<PipelineEngines(const EngineContext&)> make) {
  return [make = std::move(make)](const DepthServerOptions&,
                                  const EngineContext& context) -> absl::StatusOr<PipelineEngines> {
    return make(context);
  };
}

// SGBM with its default options, reporting cache events as the server's does.
inline std::unique_ptr<StereoEngineFactory> Sgbm(const EngineContext& context) {
  SgbmOptions options;
  options.on_cache_event = [metrics = context.metrics](CacheEvent e) {
    metrics->RecordCacheEvent("sgbm", e);
  };
  return *SgbmEngineFactory::Create(options);
}

}  // namespace depth::server::testing

#endif  // DEPTH_TESTS_SERVER_TEST_ENGINES_H_
