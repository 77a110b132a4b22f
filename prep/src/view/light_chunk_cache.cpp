// The bounded LRU cache of light chunk trees (light_chunk_cache.h). StreamedLightHierarchy,
// which reads through it, lives in partition.cpp beside InMemoryLightHierarchy and their shared
// validation.
#include "ooc/prep/view/light_chunk_cache.h"

#include <string>

#include "ooc/format/error.h"

namespace ooc::prep {

std::shared_ptr<const LightTree> SpanLightChunkSource::Chunk(std::uint32_t c) const {
  OOC_CHECK(c < chunks_.size());
  // Aliasing constructor with no owner: the caller owns the trees.
  return std::shared_ptr<const LightTree>(std::shared_ptr<const void>(), &chunks_[c]);
}

std::uint64_t LightTreeBytes(const LightTree& t) {
  return sizeof(float) * (t.leaf_energy.size() + t.leaf_position.size() + t.leaf_normal.size() +
                          t.node_energy.size() + t.node_cone.size() + t.node_bounds.size()) +
         sizeof(std::uint32_t) * (t.node_children.size() + t.node_leaf_count.size() + t.node_index.size() +
                                  t.leaf_bounce.size()) +
         sizeof(LightTree);
}

LightChunkCache::LightChunkCache(std::vector<std::uint32_t> chunk_roots,
                                 std::vector<std::uint64_t> chunk_vpls, std::uint64_t budget_bytes,
                                 Loader load)
    : roots_(std::move(chunk_roots)),
      vpls_(std::move(chunk_vpls)),
      budget_(budget_bytes),
      load_(std::move(load)) {
  OOC_CHECK(roots_.size() == vpls_.size());
}

std::shared_ptr<const LightTree> LightChunkCache::Chunk(std::uint32_t c) const {
  OOC_CHECK(c < roots_.size());
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = entries_.find(c);
    if (it != entries_.end()) {
      lru_.splice(lru_.begin(), lru_, it->second.lru);
      ++stats_.hits;
      return it->second.tree;
    }
  }
  // Load outside the lock: decoding a chunk takes milliseconds and other threads' hits must
  // not wait for it.
  auto tree = std::make_shared<const LightTree>(load_(c));
  if (tree->root != roots_[c] || tree->leaf_count() != vpls_[c])
    ThrowBadInput("light chunk " + std::to_string(c) + " read back with root " + std::to_string(tree->root) +
                  " and " + std::to_string(tree->leaf_count()) + " VPLs, but it was written with root " +
                  std::to_string(roots_[c]) + " and " + std::to_string(vpls_[c]));
  const std::uint64_t bytes = LightTreeBytes(*tree);
  std::lock_guard<std::mutex> lock(mutex_);
  ++stats_.loads;
  auto it = entries_.find(c);
  if (it != entries_.end()) {  // another thread loaded it meanwhile
    lru_.splice(lru_.begin(), lru_, it->second.lru);
    return it->second.tree;
  }
  lru_.push_front(c);
  entries_.emplace(c, Entry{tree, bytes, lru_.begin()});
  bytes_ += bytes;
  while (bytes_ > budget_ && lru_.size() > 1) {
    const std::uint32_t victim = lru_.back();
    lru_.pop_back();
    auto v = entries_.find(victim);
    bytes_ -= v->second.bytes;
    entries_.erase(v);
    ++stats_.evictions;
  }
  stats_.peak_bytes = std::max(stats_.peak_bytes, bytes_);
  return tree;
}

LightChunkCacheStats LightChunkCache::stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return stats_;
}

}  // namespace ooc::prep
