// A bounded least-recently-used map: an entry cap, an optional byte budget,
// and a hit/miss/eviction callback for metrics.
//
// Ownership: the cache owns its values; one is destroyed when evicted or when
// the cache is. References and pointers it returns stay valid until the entry
// is evicted, i.e. until the next call that may insert.
// Thread-safety: none. A cache has one owner, which either drives it from a
// single thread or holds its own lock around every call (Rectifier,
// IterationCostModel). No call blocks or fails; on_event and bytes_of run
// synchronously inside the call that causes them, so under the owner's lock.
#ifndef DEPTH_SERVER_BASE_LRU_CACHE_H_
#define DEPTH_SERVER_BASE_LRU_CACHE_H_

#include <cassert>
#include <cstddef>
#include <functional>
#include <list>
#include <utility>

#include "absl/container/flat_hash_map.h"
#include "absl/hash/hash.h"

namespace depth::server {

enum class CacheEvent { kHit, kMiss, kEviction };

template <typename Key, typename Value, typename Hash = absl::Hash<Key>>
class LruCache {
 public:
  struct Options {
    // Most entries kept (0 is taken as 1); the least recently used beyond
    // it is evicted.
    size_t max_entries = 8;
    // Most bytes kept, as bytes_of counts them; 0 = no byte cap. The least
    // recently used are evicted beyond it, but never the newest entry, which
    // stays even when alone above the budget.
    size_t max_bytes = 0;
    // The bytes one value holds; needed when max_bytes > 0. Called once per
    // insertion.
    std::function<size_t(const Value&)> bytes_of;
    // Called for every hit, miss and eviction; may be empty.
    std::function<void(CacheEvent)> on_event;
  };

  explicit LruCache(Options options) : options_(std::move(options)) {
    if (options_.max_entries == 0) options_.max_entries = 1;
    assert(options_.max_bytes == 0 || options_.bytes_of);
  }

  // The value for `key`, now the most recently used, or null; never creates.
  // Reports a hit or a miss.
  Value* Find(const Key& key) {
    auto it = index_.find(key);
    if (it == index_.end()) {
      Notify(CacheEvent::kMiss);
      return nullptr;
    }
    entries_.splice(entries_.begin(), entries_, it->second);
    Notify(CacheEvent::kHit);
    return &it->second->value;
  }

  // The value for `key`, created with `make()` (returning a Value) on a miss.
  // On a miss the entry cap is made room for before `make` runs, so the
  // evicted value is gone before its successor is built.
  template <typename Make>
  Value& GetOrCreate(const Key& key, Make&& make) {
    if (Value* found = Find(key)) return *found;
    EvictBeyond(options_.max_entries - 1);
    return Add(key, std::forward<Make>(make)());
  }

  // Stores `value` under `key` unless the key is already present, in which
  // case the present value is kept, its recency untouched, and returned
  // (callers that built a value outside their lock share the first copy).
  // Reports no hit or miss, only the evictions it causes.
  Value& InsertIfAbsent(Key key, Value value) {
    if (auto it = index_.find(key); it != index_.end()) return it->second->value;
    EvictBeyond(options_.max_entries - 1);
    return Add(std::move(key), std::move(value));
  }

  size_t size() const { return entries_.size(); }

 private:
  struct Entry {
    Key key;
    Value value;
    size_t bytes;  // as bytes_of counted them at insertion; 0 without a byte cap
  };
  using EntryList = std::list<Entry>;

  // Inserts a key known to be absent as the most recent entry, then evicts
  // the least recent ones beyond the byte budget, never this one.
  Value& Add(Key key, Value value) {
    const size_t bytes = options_.max_bytes > 0 ? options_.bytes_of(value) : 0;
    entries_.push_front(Entry{std::move(key), std::move(value), bytes});
    index_.emplace(entries_.front().key, entries_.begin());
    bytes_ += bytes;
    while (options_.max_bytes > 0 && bytes_ > options_.max_bytes && entries_.size() > 1) {
      EvictOldest();
    }
    return entries_.front().value;
  }

  void EvictBeyond(size_t entries) {
    while (entries_.size() > entries) EvictOldest();
  }

  void EvictOldest() {
    bytes_ -= entries_.back().bytes;
    index_.erase(entries_.back().key);
    entries_.pop_back();
    Notify(CacheEvent::kEviction);
  }

  void Notify(CacheEvent event) const {
    if (options_.on_event) options_.on_event(event);
  }

  Options options_;
  EntryList entries_;  // most recently used first
  absl::flat_hash_map<Key, typename EntryList::iterator, Hash> index_;
  size_t bytes_ = 0;  // sum of the entries' bytes
};

}  // namespace depth::server

#endif  // DEPTH_SERVER_BASE_LRU_CACHE_H_
