// Which evictable block the in-core buffer gives up when a load needs room (Algorithm 3's
// ASYNCHRONOUSLYLOADBLOCK; the paper's "Out-of-core Shading" names an LRU).
//
//   lru  the least recently used: the paper's choice, which needs no knowledge of the future.
//   min  the one whose next use on the travel path is farthest away, blocks never used again
//        first (Belady's MIN). SEARCHTRAVELPATH fixes the whole path before Algorithm 3 runs, so
//        the future is known exactly and nothing has to be guessed. With blocks of one size MIN
//        loads the fewest blocks of any policy; ours vary in size, where it is a heuristic, but
//        it keeps what LRU throws away in the orders that matter: a batch's light blocks while
//        its mesh blocks stream past them (sweep), a submatrix's light block between its
//        visits (naive1). docs/strategies.md has the measurements.
//
// BlockResidency (the real buffer) and BufferSimulator (its exact replay) both keep their
// evictable blocks in a FarthestNextUse under min, so both evict the same blocks in the same
// order, ties included.
#pragma once

#include <cstdint>
#include <optional>
#include <set>
#include <span>
#include <string_view>
#include <utility>
#include <vector>

#include "ooc/shade/core/travel_graph.h"

namespace ooc::shade {

enum class Eviction : std::uint8_t { kLru, kMin };

// The --eviction names, each with a line of help. ParseEviction, EvictionName, the error listing
// the names, the CLI's choices and help text, and the test that schemas/*.json enumerate the same
// names all read this table.
struct EvictionChoice {
  Eviction value;
  const char* name;
  const char* help;
};
inline constexpr EvictionChoice kEvictionChoices[] = {
    {Eviction::kMin, "min", "the one the travel path uses farthest ahead"},
    {Eviction::kLru, "lru", "the paper's least recently used"},
};

// A name of kEvictionChoices; anything else throws ooc::Error kBadArguments naming --eviction
// and listing the names.
Eviction ParseEviction(std::string_view name);
// The eviction's name in kEvictionChoices.
const char* EvictionName(Eviction eviction);

// A next use of "never again".
inline constexpr std::uint32_t kNeverUsed = 0xFFFFFFFFu;

// For each position p of `path` (a sequence of vertices of `graph`): [2p] is the next position
// after p whose vertex reads path[p]'s light block, [2p + 1] the next one that reads its mesh
// block; kNeverUsed where there is none (and for the mesh slot of a kNoMeshBlock vertex).
// Precondition: every entry < graph.vertex_count() (OOC_CHECK). O(|path| + blocks).
std::vector<std::uint32_t> NextUses(const TravelGraph& graph, std::span<const std::uint32_t> path);

// The evictable blocks under min, by block key: PopFarthest returns the one whose next use is
// the largest (kNeverUsed first), the larger key on a tie. O(log n) per operation.
class FarthestNextUse {
 public:
  explicit FarthestNextUse(std::uint32_t key_count);
  // Precondition: key absent.
  void Insert(std::uint32_t key, std::uint32_t next_use);
  // Whether key was present (it is absent afterwards).
  bool Remove(std::uint32_t key);
  bool Contains(std::uint32_t key) const { return next_use_[key] != kAbsent; }
  std::optional<std::uint32_t> PopFarthest();
  std::size_t size() const { return order_.size(); }
  // Whether popping farthest first, passing over the keys skip_a and skip_b, frees `bytes` of
  // `graph`'s blocks before it reaches one whose next use is below `horizon`. O(blocks popped).
  bool FreesBeyond(const TravelGraph& graph, std::uint64_t bytes, std::uint32_t horizon, std::uint32_t skip_a,
                   std::uint32_t skip_b) const;

 private:
  static constexpr std::uint64_t kAbsent = ~std::uint64_t{0};
  std::set<std::pair<std::uint32_t, std::uint32_t>> order_;  // (next use, key)
  std::vector<std::uint64_t> next_use_;                      // per key; kAbsent when not in order_
};

// Under min, the next uses of the locked blocks, each block's from its latest Lock: what it
// will be evicted by once it is unlocked. O(log n) per operation.
class LockedNextUses {
 public:
  // A block is locked again (was_locked: it already was, at `previous`) with `next_use`.
  void Lock(bool was_locked, std::uint32_t previous, std::uint32_t next_use);
  // A block's last lock, of `next_use`, is released. Precondition: that lock is held.
  void Unlock(std::uint32_t next_use);
  // The largest, 0 when nothing is locked.
  std::uint32_t Largest() const { return uses_.empty() ? 0 : *uses_.rbegin(); }

 private:
  std::multiset<std::uint32_t> uses_;
};

// The prefetch rule under min, "do no harm" (Cao, Felten, Karlin and Li, SIGMETRICS 1995): a
// vertex NEXTIO would load ahead of its turn may evict only blocks whose next use is no sooner
// than that of every locked block. Otherwise the prefetch waits: the locked blocks belong to the
// vertices being visited or already scheduled, and once one of them is unlocked a block of
// theirs that is used later (or never again) is what MIN would evict instead. Prefetching
// without the rule evicts blocks needed sooner, and reloads them: bunny-box at 1/8 loads 2.15x
// its blocks with the rule off and 1.88x with it on, what MIN without any prefetch loads on that
// path (docs/strategies.md).
// True when `missing` bytes fit in `free_bytes`, or in `free_bytes` plus the evictable blocks
// (but own_a and own_b, the vertex's own, which its LOCKBLOCK takes first) popped farthest first
// down to the horizon locked.Largest().
bool PrefetchDoesNoHarm(const TravelGraph& graph, const FarthestNextUse& evictable,
                        const LockedNextUses& locked, std::uint64_t missing, std::uint64_t free_bytes,
                        std::uint32_t own_a, std::uint32_t own_b);

}  // namespace ooc::shade
