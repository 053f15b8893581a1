// The embedded classical engine: OpenCV's semi-global block matching (3-way)
// run from both views, so that a left-right consistency check yields a
// confidence map. Needs no weights and no mono maps. Takes RGB pairs and gray
// ones (CV_8UC1; CV_16UC1 pairs are min-max normalised jointly to 8 bits).
//
// Both views are matched on every pair, so one left-right check serves both
// confidence outputs: StereoOutput.confidence and (with want_right_view)
// stereo_confidence are the same map, and disparity_right is the right
// view's own matching (0 where unknown).
#ifndef DEPTH_SERVER_ENGINES_SGBM_ENGINE_H_
#define DEPTH_SERVER_ENGINES_SGBM_ENGINE_H_

#include <memory>

#include "absl/status/statusor.h"
#include "server/engine_api/engine.h"
#include "server/base/lru_cache.h"

namespace depth::server {

struct SgbmOptions {
  // Disparity search range as a fraction of the image width, rounded up to a
  // multiple of 16 (Middlebury-like scenes reach about a quarter of the width),
  // for inputs whose max_disparity is 0; theirs is rounded up likewise.
  double max_disparity_fraction = 0.25;
  // A search range in pixels for those inputs instead (a model repository's
  // max_disparity); 0: the fraction above.
  int max_disparity = 0;
  // Matching window side in pixels (odd).
  int block_size = 5;
  // Left-right disagreement in pixels at which confidence reaches 0; a pixel
  // whose two disparities differ by d gets confidence 1 - d / this.
  double lr_tolerance_px = 2.0;
  // Matchers kept per engine instance, one entry per (input size, range).
  size_t cache_capacity = 8;
  std::function<void(CacheEvent)> on_cache_event;
};

class SgbmEngineFactory final : public StereoEngineFactory {
 public:
  static absl::StatusOr<std::unique_ptr<SgbmEngineFactory>> Create(const SgbmOptions& options);

  absl::StatusOr<std::unique_ptr<StereoEngine>> CreateInstance() override;
  EngineIdentity Identity() const override;
  bool NeedsMono() const override { return false; }
  // SgbmPeakBytes (memory_model.h) at the search range the pair would get.
  std::optional<int64_t> EstimatePeakBytes(int width, int height, int batch,
                                           const StereoInput& options) const override;

 private:
  explicit SgbmEngineFactory(const SgbmOptions& options) : options_(options) {}
  SgbmOptions options_;
};

}  // namespace depth::server

#endif  // DEPTH_SERVER_ENGINES_SGBM_ENGINE_H_
