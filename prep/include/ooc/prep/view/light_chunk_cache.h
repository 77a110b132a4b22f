// The light chunk trees after CREATEANDSTREAMOUTCHUNK (Algorithm 1 of the paper, line 14): PARTITIONMATRIX
// (line 22) and the light half of PACKCHUNKINTOBLOCK (line 24) read them back through a bounded
// LRU cache instead of keeping every tree in memory (so peak RSS stays near --host-budget
// whatever the VPL count).
#pragma once

#include <cstdint>
#include <functional>
#include <list>
#include <memory>
#include <mutex>
#include <span>
#include <unordered_map>
#include <vector>

#include "ooc/format/chunks.h"
#include "ooc/prep/view/partition.h"

namespace ooc::prep {

// The fraction of --host-budget the light chunk cache may hold during PARTITIONMATRIX and the
// light blocks. The VPL and triangle sorts are finished by then; what else is in memory is the
// view's samples, the sample tree, the submatrices and (until the importer streams) the scene.
inline constexpr double kLightCacheBudgetFraction = 0.25;

// Where the chunk trees of a two-level light hierarchy come from. Chunk(c) may be called from
// several threads at once; the tree stays valid while the returned pointer is held.
class LightChunkSource {
 public:
  virtual ~LightChunkSource() = default;
  virtual std::size_t chunk_count() const = 0;
  // Chunk c's root reference and VPL count, known without loading the tree.
  virtual std::uint32_t ChunkRoot(std::uint32_t c) const = 0;
  virtual std::uint64_t ChunkVpls(std::uint32_t c) const = 0;
  // Precondition: c < chunk_count() (OOC_CHECK).
  virtual std::shared_ptr<const LightTree> Chunk(std::uint32_t c) const = 0;
};

// Chunk trees held by the caller (tests, small scenes): no copy; they must outlive the source.
class SpanLightChunkSource final : public LightChunkSource {
 public:
  explicit SpanLightChunkSource(std::span<const LightTree> chunks) : chunks_(chunks) {}
  std::size_t chunk_count() const override { return chunks_.size(); }
  std::uint32_t ChunkRoot(std::uint32_t c) const override { return chunks_[c].root; }
  std::uint64_t ChunkVpls(std::uint32_t c) const override { return chunks_[c].leaf_count(); }
  std::shared_ptr<const LightTree> Chunk(std::uint32_t c) const override;

 private:
  std::span<const LightTree> chunks_;
};

// Host bytes of a tree's arrays (what the cache charges for it).
std::uint64_t LightTreeBytes(const LightTree& tree);

struct LightChunkCacheStats {
  std::uint64_t hits = 0, loads = 0, evictions = 0;
  std::uint64_t peak_bytes = 0;  // largest total of cached trees (pinned trees beyond it not counted)
};

// An LRU cache of chunk trees by bytes. Chunk(c) returns the cached tree or calls
// load(c) (outside the lock; two threads missing the same chunk may both load it, the second
// result is dropped). After a load the least recently used trees are evicted until the total is
// within budget_bytes; the newest tree always stays, so a budget below one chunk still works
// (every access then loads). An evicted tree a caller still holds lives until it is released.
// Each loaded tree is checked against the chunk's recorded root and VPL count
// (Error(kBadInput) naming the chunk otherwise); load's own errors propagate.
// Memory: at most budget_bytes plus one tree cached, plus the trees callers hold. Thread-safe.
class LightChunkCache final : public LightChunkSource {
 public:
  using Loader = std::function<LightTree(std::uint32_t chunk)>;
  LightChunkCache(std::vector<std::uint32_t> chunk_roots, std::vector<std::uint64_t> chunk_vpls,
                  std::uint64_t budget_bytes, Loader load);
  std::size_t chunk_count() const override { return roots_.size(); }
  std::uint32_t ChunkRoot(std::uint32_t c) const override { return roots_[c]; }
  std::uint64_t ChunkVpls(std::uint32_t c) const override { return vpls_[c]; }
  std::shared_ptr<const LightTree> Chunk(std::uint32_t c) const override;
  LightChunkCacheStats stats() const;
  std::uint64_t budget_bytes() const { return budget_; }

 private:
  struct Entry {
    std::shared_ptr<const LightTree> tree;
    std::uint64_t bytes = 0;
    std::list<std::uint32_t>::iterator lru;  // position in lru_ (front = most recent)
  };
  std::vector<std::uint32_t> roots_;
  std::vector<std::uint64_t> vpls_;
  std::uint64_t budget_;
  Loader load_;
  mutable std::mutex mutex_;
  mutable std::unordered_map<std::uint32_t, Entry> entries_;
  mutable std::list<std::uint32_t> lru_;
  mutable std::uint64_t bytes_ = 0;
  mutable LightChunkCacheStats stats_;
};

// The two-level light hierarchy (top-level tree over chunks + chunk trees from a
// LightChunkSource) as PARTITIONMATRIX sees it; Node() gives exactly what
// InMemoryLightHierarchy gives for the same trees. The constructor validates the top-level tree
// as InMemoryLightHierarchy does, against the source's chunk VPL counts (Error(kBadInput));
// chunk trees are validated when they are decoded. `top` and `chunks` must outlive the hierarchy. Thread-safe
// when the source is.
class StreamedLightHierarchy final : public LightHierarchy {
 public:
  StreamedLightHierarchy(const LightTree& top, const LightChunkSource& chunks);
  LightNodeRef Root() const override { return root_; }
  LightNodeInfo Node(LightNodeRef ref) const override;
  std::uint64_t VplCount() const override { return vpl_count_; }

 private:
  LightNodeRef Canonical(LightNodeRef ref) const;
  const LightTree& top_;
  const LightChunkSource& chunks_;
  LightNodeRef root_;
  std::uint64_t vpl_count_ = 0;
  std::vector<std::uint64_t> top_vpls_;
};

}  // namespace ooc::prep
