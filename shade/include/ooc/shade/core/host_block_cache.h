// The host level of the paper's two-level scheme (disk -> host -> device, "Out-of-core Shading"):
// a bounded cache of blocks as prepared for upload (verified, decoded and, for a mesh block,
// repacked with its BVH collapsed to 4-wide), so a block the device evicted and needs again
// skips both the read and the preparation.
//
// It is bookkeeping plus the prepared data (type-erased, shared_ptr<const void>); it never
// reads or uploads itself. The backend calls, on the scheduler's thread, in the scheduler's
// order (so everything here is deterministic, and a fake backend replaying the same scheduler
// predicts it exactly: PredictHostCache):
//   Request(key)     the device begins to load block `key` (ShadingBackend::BeginLoad). The
//                    answer: kHit (its prepared data is here, pinned until Complete), kRead (read
//                    it from disk: its in-flight bytes are held), or kDeferred (no room now: the
//                    blocks in flight hold the pool; it starts, in request order, at a Complete).
//   Complete(key)    its upload is done (ShadingBackend::WaitLoaded): the in-flight bytes are
//                    released, the prepared data is kept (as kept_bytes) when the budget allows,
//                    and the deferred requests that fit now start (returned, in order).
// Bytes: current = the in-flight bytes of the blocks being read or prepared (read_bytes +
// kept_bytes: the payloads as read and the arrays prepared from them exist at once) + the kept
// bytes of the pinned hits and of the cached blocks. With a budget it never exceeds it
// (OOC_CHECK): a request that does not fit evicts cached blocks, then waits (kDeferred).
//
// Eviction: kMin evicts the cached block whose next request is farthest ahead in the future
// SetFuture gave (the device's load sequence for the window, which the scheduler fixes: Belady
// over the host's own request stream), blocks not requested again first, least recently used
// among those; kLru the least recently used. Where a request differs from the future given, the
// rest of the window falls back to LRU.
//
// Budget 0: no cache (shade before the host level): nothing kept after its upload, nothing
// deferred; the counters still count (every request a miss, peak = the most in flight).
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <set>
#include <span>
#include <tuple>
#include <utility>
#include <vector>

#include "ooc/shade/core/eviction.h"
#include "ooc/shade/core/scheduler.h"
#include "ooc/shade/core/travel_graph.h"

namespace ooc::shade {

// What a block costs on the host, by the archive's payload sizes.
struct HostBlockCost {
  std::uint64_t read_bytes = 0;  // its payloads, as read from disk
  std::uint64_t kept_bytes = 0;  // an upper bound of its prepared data, what the cache holds
  // While it is read and prepared: read + kept where preparing copies (mesh blocks), read where
  // the prepared data is the payload itself (light blocks).
  std::uint64_t in_flight_bytes = 0;
};

struct HostCacheStats {
  std::uint64_t budget_bytes = 0;  // the pool for blocks (0: no cache)
  std::uint64_t hits = 0;          // requests served from the cache
  std::uint64_t misses = 0;        // requests read from disk
  std::uint64_t bytes_from_disk = 0;
  std::uint64_t evictions = 0;  // cached blocks dropped to make room
  std::uint64_t deferred = 0;   // requests that waited for room
  std::uint64_t current_bytes = 0, peak_bytes = 0;
};

class HostBlockCache {
 public:
  enum class Outcome : std::uint8_t { kHit, kRead, kDeferred };
  struct Started {
    std::uint32_t key;
    bool hit;
  };

  // Keys 0 .. costs.size()-1. Precondition with a budget: every block's in-flight bytes fit it.
  HostBlockCache(std::vector<HostBlockCost> costs, std::uint64_t budget_bytes, Eviction eviction);

  // The device's coming loads (block keys, in order) for MIN; replaces the previous window's.
  void SetFuture(std::vector<std::uint32_t> keys);
  Outcome Request(std::uint32_t key);
  // `prepared`: the block's data as the backend prepared it (ignored for a hit, which keeps its
  // own; may be null). Returns the deferred requests that start now.
  std::vector<Started> Complete(std::uint32_t key, std::shared_ptr<const void> prepared);
  // The prepared data of a cached or pinned block (null if there is none).
  std::shared_ptr<const void> Data(std::uint32_t key) const;
  bool Cached(std::uint32_t key) const { return entries_[key].state == State::kCached; }
  bool Deferred(std::uint32_t key) const { return entries_[key].queued; }

  const HostCacheStats& stats() const { return stats_; }
  const HostBlockCost& cost(std::uint32_t key) const { return costs_[key]; }
  std::uint32_t key_count() const { return std::uint32_t(costs_.size()); }

 private:
  enum class State : std::uint8_t { kAbsent, kReading, kPinnedHit, kCached };
  struct Entry {
    State state = State::kAbsent;
    bool queued = false;         // requested, waiting in queue_ (cached or absent meanwhile)
    std::uint64_t next_use = 0;  // its rank: index in future_ of its next request; kNever if none
    std::uint64_t after = 0;     // queued: the next use once its request starts
    std::uint64_t stamp = 0;     // LRU time of its latest request
    std::shared_ptr<const void> data;
  };
  static constexpr std::uint64_t kNever = ~std::uint64_t{0};
  // Evictable order: the largest tuple goes first (farthest next use, then the oldest stamp).
  using Rank = std::tuple<std::uint64_t, std::uint64_t, std::uint32_t>;
  Rank RankOf(std::uint32_t key) const;
  // Moves a cached entry to its new rank.
  void Rerank(std::uint32_t key, std::uint64_t next_use);
  // Advances the future past this request of `key`: (this request's index, the next one's).
  std::pair<std::uint64_t, std::uint64_t> Advance(std::uint32_t key);
  void DropFuture();
  bool MakeRoom(std::uint64_t bytes);
  std::optional<Started> TryStart(std::uint32_t key);
  void Hold(std::uint64_t bytes);
  void Release(std::uint64_t bytes);

  std::vector<HostBlockCost> costs_;
  std::uint64_t budget_;
  Eviction eviction_;
  std::vector<Entry> entries_;
  std::set<Rank> evictable_;
  std::uint64_t evictable_bytes_ = 0;
  std::vector<std::uint32_t> queue_;  // deferred keys, in request order
  std::size_t queue_head_ = 0;
  // MIN: the future, each request's next request of the same key, and where the stream is.
  std::vector<std::uint32_t> future_;
  std::vector<std::uint64_t> future_next_;
  std::size_t cursor_ = 0;
  bool future_valid_ = false;
  std::uint64_t clock_ = 0;
  HostCacheStats stats_;
};

// The block loads Scheduler::Run will begin along `path` under `options`, in order (a dry run of
// the scheduler over a backend that only records): the future HostBlockCache::SetFuture takes.
std::vector<BlockId> ScheduledLoads(const TravelGraph& graph, std::vector<std::uint32_t> path,
                                    const SchedulerOptions& options);

// The cache's key of a block: light block l is key l, mesh block j key light_blocks + j, with
// light_blocks the archive's light-block count (the travel graphs of all windows share them).
inline std::uint32_t HostBlockKey(BlockId b, std::uint32_t light_blocks) {
  return b.kind == BlockKind::kLight ? b.index : light_blocks + b.index;
}

// Replays a render's window on `cache` without shading: SetFuture(ScheduledLoads), then the
// scheduler over a backend that calls Request and Complete as VulkanShadingBackend does. The
// stats it leaves are the render's (plan's prediction of the host level). Returns the blocks the
// device holds at the end, which the next window's scheduler starts from (options.resident).
std::vector<CarriedBlock> ReplayHostCache(const TravelGraph& graph, std::vector<std::uint32_t> path,
                                          const SchedulerOptions& options, HostBlockCache& cache,
                                          std::uint32_t light_blocks);

}  // namespace ooc::shade
