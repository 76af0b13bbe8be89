// A thread-safe LRU cache bounded by an estimated byte size, with hit / miss /
// eviction counts. Values are shared_ptr<const V>: an evicted entry stays alive for as
// long as a session still uses it, so eviction only stops sharing, never breaks a user.
#ifndef OPPORTUNE_SERVER_LRU_CACHE_H_
#define OPPORTUNE_SERVER_LRU_CACHE_H_

#include <cstdint>
#include <list>
#include <memory>
#include <string>
#include <utility>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_map.h"
#include "absl/synchronization/mutex.h"

namespace opportune::server {

struct CacheCounts {
  uint64_t entries = 0;
  uint64_t hits = 0;
  uint64_t misses = 0;
  uint64_t evictions = 0;
  uint64_t bytes = 0;
  uint64_t capacity_bytes = 0;
};

template <typename V>
class LruCache {
 public:
  explicit LruCache(uint64_t capacity_bytes) : capacity_(capacity_bytes) {}

  // The value under `key`, or null (a miss). Counts the hit or miss.
  std::shared_ptr<const V> Find(const std::string& key) {
    absl::MutexLock lock(&mu_);
    auto it = index_.find(key);
    if (it == index_.end()) {
      ++misses_;
      return nullptr;
    }
    ++hits_;
    order_.splice(order_.begin(), order_, it->second);
    return it->second->value;
  }

  // Inserts (or replaces) and evicts least recently used entries beyond the capacity.
  // An entry larger than the whole capacity is not kept.
  void Insert(const std::string& key, std::shared_ptr<const V> value, uint64_t bytes) {
    absl::MutexLock lock(&mu_);
    if (auto it = index_.find(key); it != index_.end()) {
      bytes_ -= it->second->bytes;
      order_.erase(it->second);
      index_.erase(it);
    }
    if (bytes > capacity_) return;
    order_.push_front(Entry{key, std::move(value), bytes});
    index_[key] = order_.begin();
    bytes_ += bytes;
    while (bytes_ > capacity_) {
      const Entry& last = order_.back();
      bytes_ -= last.bytes;
      index_.erase(last.key);
      order_.pop_back();
      ++evictions_;
    }
  }

  // Evicts least recently used entries that nobody else holds until at least `bytes`
  // are freed (or none is left); returns the bytes freed.
  uint64_t EvictUnshared(uint64_t bytes) {
    absl::MutexLock lock(&mu_);
    uint64_t freed = 0;
    for (auto it = order_.end(); it != order_.begin() && freed < bytes;) {
      --it;
      if (it->value.use_count() != 1) continue;
      freed += it->bytes;
      bytes_ -= it->bytes;
      index_.erase(it->key);
      it = order_.erase(it);
      ++evictions_;
    }
    return freed;
  }

  CacheCounts Counts() const {
    absl::MutexLock lock(&mu_);
    return {index_.size(), hits_, misses_, evictions_, bytes_, capacity_};
  }

 private:
  struct Entry {
    std::string key;
    std::shared_ptr<const V> value;
    uint64_t bytes;
  };

  const uint64_t capacity_;
  mutable absl::Mutex mu_;
  std::list<Entry> order_ ABSL_GUARDED_BY(mu_);  // most recent first
  absl::flat_hash_map<std::string, typename std::list<Entry>::iterator> index_
      ABSL_GUARDED_BY(mu_);
  uint64_t bytes_ ABSL_GUARDED_BY(mu_) = 0;
  uint64_t hits_ ABSL_GUARDED_BY(mu_) = 0;
  uint64_t misses_ ABSL_GUARDED_BY(mu_) = 0;
  uint64_t evictions_ ABSL_GUARDED_BY(mu_) = 0;
};

}  // namespace opportune::server

#endif  // OPPORTUNE_SERVER_LRU_CACHE_H_
