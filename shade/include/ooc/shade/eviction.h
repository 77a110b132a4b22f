// Which evictable block the in-core buffer gives up when a load needs room (Algorithm 3's
// ASYNCHRONOUSLYLOADBLOCK; seed §3 names an LRU).
//
//   lru  the least recently used: the seed's choice, which needs no knowledge of the future.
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

#include "ooc/shade/travel_graph.h"

namespace ooc::shade {

enum class Eviction : std::uint8_t { kLru, kMin };

// "lru" or "min"; anything else throws ooc::Error kBadArguments naming --eviction.
Eviction ParseEviction(std::string_view name);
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

 private:
  static constexpr std::uint64_t kAbsent = ~std::uint64_t{0};
  std::set<std::pair<std::uint32_t, std::uint32_t>> order_;  // (next use, key)
  std::vector<std::uint64_t> next_use_;                       // per key; kAbsent when not in order_
};

}  // namespace ooc::shade
