// Rectifying raw stereo views: remap tables per (calibration, image size),
// built once and kept in a bounded LRU (LruCache) shared by every caller.
// Thread-safe: the Rectifier owns the cache and holds its mutex only around
// the cache's lookups and insertions (and their event callbacks); tables are
// built outside it (two callers missing the same key at once may both build;
// one copy is kept) and are immutable once published, so callers remap
// concurrently without a lock. Tables() blocks only to build tables on a miss.
#ifndef DEPTH_SERVER_CODEC_RECTIFIER_H_
#define DEPTH_SERVER_CODEC_RECTIFIER_H_

#include <cstddef>
#include <functional>
#include <memory>
#include <string>
#include <utility>

#include <opencv2/core/mat.hpp>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "server/codec/calibration.h"
#include "server/base/lru_cache.h"

namespace depth::server {

// initUndistortRectifyMap's fixed-point tables (CV_16SC2 integer positions +
// CV_16UC1 1/32-pixel fractions) rather than CV_32FC1 ones: 6 bytes per pixel
// instead of 8 in the cache, and a remap as fast or slightly faster (5.9 vs
// 6.2 ms per 640x480 RGB pair on one thread, bench/rectification_bench.cc);
// building them costs more (6.5 vs 1.8 ms), but only on a miss. The price
// is a 1/32-pixel quantisation of the sample positions.
struct RectificationTables {
  RectifiedGeometry geometry;
  cv::Mat left_map1, left_map2;
  cv::Mat right_map1, right_map2;

  size_t bytes() const;
};

enum class StereoView { kLeft, kRight };

// Builds the tables of an unrectified model for width x height images.
// INVALID_ARGUMENT as RectifiedGeometryOf.
absl::StatusOr<std::shared_ptr<const RectificationTables>> BuildRectificationTables(
    const StereoCameraModel& model, int width, int height);

// One raw view (8- or 16-bit images of 1 or 3 channels, CV_32FC1 maps) into
// the rectified frame: bilinear, 0 outside the raw image.
cv::Mat RectifyView(const RectificationTables& tables, StereoView view, const cv::Mat& raw);

class Rectifier {
 public:
  struct Options {
    // Most tables kept; the least recently used beyond it is evicted.
    size_t max_entries = 16;
    // Most table bytes kept (a 640x480 pair's tables take 3.7 MB, a 4K
    // pair's 100 MB); 0 = no byte cap. The newest entry is kept even when
    // alone above it.
    size_t max_bytes = size_t{256} << 20;
    // Called for every hit, miss and eviction (metrics); may be empty. Called
    // with the cache's lock held: it must not call back into the Rectifier.
    std::function<void(CacheEvent)> on_event;
  };

  explicit Rectifier(Options options);

  // The tables of an unrectified `model` for width x height images.
  absl::StatusOr<std::shared_ptr<const RectificationTables>> Tables(const StereoCameraModel& model,
                                                                   int width, int height);

  size_t size() const;

 private:
  // Keyed by every number the tables depend on (CacheKey in rectifier.cc).
  using TableCache = LruCache<std::string, std::shared_ptr<const RectificationTables>>;

  mutable absl::Mutex mu_;
  TableCache cache_ ABSL_GUARDED_BY(mu_);
};

}  // namespace depth::server

#endif  // DEPTH_SERVER_CODEC_RECTIFIER_H_
