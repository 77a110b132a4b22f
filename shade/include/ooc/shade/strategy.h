// SEARCHTRAVELPATH (seed Algorithm 3 line 3): graph traversal strategies of seed §3.1.
//
// Deterministic strategies, Algorithm 4 (strategy_naive.cpp, strategy_mst.cpp):
//   naive1  from a RANDOM start, SHORTESTEDGE among unvisited vertices sharing the current
//           submatrix until none is left, then one step to the nearest unvisited vertex sharing
//           the current mesh block, and again;
//   naive2  the same with mesh block first, then submatrix;
//   mst     the nearest unvisited vertex, whatever it shares (SHORTESTEDGE over the whole
//           unvisited_list).
// Where the seed's naive loop ends at NULL while unvisited vertices remain (the graph has
// several components, or the current vertex has no unvisited neighbour of the asked kind), we
// continue from a new vertex drawn by the seed's RANDOM from unvisited_list, so a path holds
// every vertex exactly once. mst never needs this: its SHORTESTEDGE spans all unvisited
// vertices.
//
// Cost: O(V log V) to build the graph (BuildGraph sorts its lists), then O(V) amortised per
// search (mst: O(V log V), one more sort), with no scan of all unvisited vertices per step: the graph's CSR lists are sorted by the weight into each entry,
// so SHORTESTEDGE over a list is its first unvisited entry, found by a per-list cursor that only
// moves forward; mst's "nearest non-neighbour" is the first unvisited vertex of a global order
// by VertexBytes, again with a forward cursor; RANDOM draws from an array of the unvisited
// vertices with swap-removal.
//
// The non-deterministic strategies (local, ant: Algorithms 5-6) are not in this build yet.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "ooc/shade/travel_graph.h"

namespace ooc::shade {

enum class Strategy { kNaive1, kNaive2, kMst };

struct StrategyParams {
  std::uint64_t seed = 1;  // seeds RANDOM (the start vertex and restarts)
};

// Parses --strategy. "naive1", "naive2", "mst"; "auto" is naive1 in this build (it keeps one
// submatrix state alive at a time, so it runs at the smallest budget; the measured rule of
// issue 5 replaces this). "local" and "ant" throw ooc::Error kUnsupported ("not implemented in
// this build"); anything else throws kBadArguments listing the names. Safe on any input.
Strategy ParseStrategy(std::string_view name);
// "naive1", "naive2", "mst".
const char* StrategyName(Strategy strategy);

// SEARCHTRAVELPATH: a permutation of 0 .. graph.vertex_count()-1 in visiting order.
// Deterministic for a given graph, strategy and params.seed. Precondition: `graph` came from
// BuildGraph.
std::vector<std::uint32_t> SearchTravelPath(const TravelGraph& graph, Strategy strategy,
                                            const StrategyParams& params);

// The strategies themselves (SearchTravelPath dispatches to them). Algorithm 4's NAIVEONE,
// NAIVETWO and MST.
std::vector<std::uint32_t> NaiveOne(const TravelGraph& graph, const StrategyParams& params);
std::vector<std::uint32_t> NaiveTwo(const TravelGraph& graph, const StrategyParams& params);
std::vector<std::uint32_t> Mst(const TravelGraph& graph, const StrategyParams& params);

namespace detail {

// unvisited_list of Algorithm 4 with the two searches the strategies need, both amortised O(1):
// RANDOM (a uniform draw from a seeded generator) and SHORTESTEDGE over a submatrix's or a
// mesh block's vertices (the first unvisited entry of its sorted CSR list).
class UnvisitedList {
 public:
  UnvisitedList(const TravelGraph& graph, std::uint64_t seed);
  bool empty() const { return live_.empty(); }
  bool visited(std::uint32_t v) const { return position_[v] == kVisited; }
  // Removes v. Precondition: v is unvisited (OOC_CHECK).
  void Remove(std::uint32_t v);
  // RANDOM: an unvisited vertex, or kNone when empty.
  std::uint32_t Random();
  // SHORTESTEDGE(u, all unvisited vertices sharing submatrix i / mesh block j): the nearest,
  // or kNone. kNoMeshBlock has no list and returns kNone.
  std::uint32_t ShortestEdgeInSubmatrix(std::uint32_t i);
  std::uint32_t ShortestEdgeInMeshBlock(std::uint32_t j);
  static constexpr std::uint32_t kNone = 0xFFFFFFFFu;

 private:
  static constexpr std::uint32_t kVisited = 0xFFFFFFFFu;
  const TravelGraph& graph_;
  std::vector<std::uint32_t> live_;                            // unvisited vertices, any order
  std::vector<std::uint32_t> position_;                        // v -> index in live_, or kVisited
  std::vector<std::uint32_t> submatrix_cursor_, mesh_cursor_;  // forward cursors into the CSR
  std::uint64_t rng_state_;
};

}  // namespace detail
}  // namespace ooc::shade
