// A bounded LRU of what an engine derives from an input size (configured
// matchers, padding geometry, grids, preallocated buffers). One cache belongs
// to one engine instance, which a single worker thread drives, so the cache is
// not synchronised. Values are created on a miss and destroyed on eviction.
#ifndef DEPTH_SERVER_SCHEDULING_RESOLUTION_CACHE_H_
#define DEPTH_SERVER_SCHEDULING_RESOLUTION_CACHE_H_

#include <cstddef>
#include <functional>
#include <list>
#include <memory>
#include <utility>

#include "absl/container/flat_hash_map.h"
#include "absl/hash/hash.h"

namespace depth::server {

struct ResolutionKey {
  int width = 0;
  int height = 0;
  int batch_size = 1;
  // Any other setting the derived state depends on (SGBM: its disparity
  // range); 0 when there is none.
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

enum class CacheEvent { kHit, kMiss, kEviction };

template <typename Value>
class ResolutionCache {
 public:
  struct Options {
    // Most sizes kept at once; the least recently used is evicted beyond it.
    size_t capacity = 8;
    // Called for every hit, miss and eviction (metrics); may be empty.
    std::function<void(CacheEvent)> on_event;
  };

  explicit ResolutionCache(Options options) : options_(std::move(options)) {
    if (options_.capacity == 0) options_.capacity = 1;
  }

  // Returns the value for `key`, creating it with `make()` on a miss. The
  // reference stays valid until the next call.
  template <typename Make>
  Value& GetOrCreate(const ResolutionKey& key, Make&& make) {
    if (auto it = index_.find(key); it != index_.end()) {
      entries_.splice(entries_.begin(), entries_, it->second);
      Notify(CacheEvent::kHit);
      return *it->second->second;
    }
    Notify(CacheEvent::kMiss);
    if (entries_.size() >= options_.capacity) {
      index_.erase(entries_.back().first);
      entries_.pop_back();
      Notify(CacheEvent::kEviction);
    }
    entries_.emplace_front(key, make());
    index_[key] = entries_.begin();
    return *entries_.front().second;
  }

  // The value for `key` (now the most recently used) or null; never creates.
  Value* Find(const ResolutionKey& key) {
    auto it = index_.find(key);
    if (it == index_.end()) return nullptr;
    entries_.splice(entries_.begin(), entries_, it->second);
    return it->second->second.get();
  }

  size_t size() const { return entries_.size(); }

 private:
  using Entry = std::pair<ResolutionKey, std::unique_ptr<Value>>;

  void Notify(CacheEvent event) const {
    if (options_.on_event) options_.on_event(event);
  }

  Options options_;
  std::list<Entry> entries_;  // most recently used first
  absl::flat_hash_map<ResolutionKey, typename std::list<Entry>::iterator> index_;
};

}  // namespace depth::server

#endif  // DEPTH_SERVER_SCHEDULING_RESOLUTION_CACHE_H_
