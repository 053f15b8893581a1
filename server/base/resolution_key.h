// What an engine's derived state (configured matchers, padding geometry,
// grids, cost estimates) depends on: an input size and batch size, plus one
// engine-specific setting. The key of LruCache<ResolutionKey, ...> caches.
#ifndef DEPTH_SERVER_BASE_RESOLUTION_KEY_H_
#define DEPTH_SERVER_BASE_RESOLUTION_KEY_H_

#include <utility>

namespace depth::server {

struct ResolutionKey {
  int width = 0;
  int height = 0;
  int batch_size = 1;
  // Any other setting the derived state depends on (SGBM's matchers: the
  // disparity range; Stereo Anywhere's iteration costs: vol_downsample); 0
  // when there is none.
  int variant = 0;

  bool operator==(const ResolutionKey& o) const {
    return width == o.width && height == o.height && batch_size == o.batch_size &&
           variant == o.variant;
  }
  template <typename H>
  friend H AbslHashValue(H h, const ResolutionKey& k) {
    return H::combine(std::move(h), k.width, k.height, k.batch_size, k.variant);
  }
};

}  // namespace depth::server

#endif  // DEPTH_SERVER_BASE_RESOLUTION_KEY_H_
