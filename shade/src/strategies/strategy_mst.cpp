// MST, Algorithm 4 of the paper: from a RANDOM start, always move to the nearest unvisited vertex,
// whatever it shares with the current one.
//
// SHORTESTEDGE(u, unvisited_list) without scanning unvisited_list: the nearest unvisited vertex
// is one of three candidates, each the first unvisited entry of a sorted list:
//   a  nearest sharing u's submatrix  (u's submatrix list, sorted by mesh-block bytes);
//   b  nearest sharing u's mesh block (u's mesh list, sorted by submatrix bytes);
//   c  the unvisited vertex with the fewest VertexBytes (a global list sorted by them).
// Any unvisited vertex x sharing a block with u weighs at least as much as a or b; one sharing
// nothing weighs VertexBytes(x) >= VertexBytes(c) >= EdgeWeight(u, c). So the minimum of the
// three true edge weights is SHORTESTEDGE over all of unvisited_list.
#include <algorithm>
#include <numeric>

#include "ooc/shade/strategies/strategy.h"
#include "strategy_internal.h"

namespace ooc::shade {

std::vector<std::uint32_t> Mst(const TravelGraph& graph, const StrategyParams& params) {
  const std::uint32_t n = graph.vertex_count();
  detail::UnvisitedList unvisited(graph, params.seed);
  const std::vector<std::uint32_t> by_bytes = detail::VerticesByBytes(graph);
  std::uint32_t global_cursor = 0;

  constexpr std::uint32_t kNone = detail::UnvisitedList::kNone;
  std::vector<std::uint32_t> path;
  path.reserve(n);
  std::uint32_t u = unvisited.Random();
  while (u != kNone) {
    path.push_back(u);
    unvisited.Remove(u);
    const TravelVertex& t = graph.vertices[u];
    while (global_cursor < n && unvisited.visited(by_bytes[global_cursor])) ++global_cursor;
    // Candidates in tie-break order: staying on the submatrix first finishes its state sooner.
    const std::uint32_t candidates[3] = {unvisited.ShortestEdgeInSubmatrix(t.submatrix),
                                         unvisited.ShortestEdgeInMeshBlock(t.mesh_block),
                                         global_cursor < n ? by_bytes[global_cursor] : kNone};
    std::uint32_t best = kNone;
    std::uint64_t best_weight = 0;
    for (std::uint32_t c : candidates) {
      if (c == kNone) continue;
      const std::uint64_t w = graph.EdgeWeight(u, c);
      if (best == kNone || w < best_weight) {
        best = c;
        best_weight = w;
      }
    }
    u = best;
  }
  return path;
}

}  // namespace ooc::shade
