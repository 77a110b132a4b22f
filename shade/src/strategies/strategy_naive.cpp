// NAIVEONE and NAIVETWO, Algorithm 4 of the paper.
#include <algorithm>
#include <vector>

#include "ooc/format/error.h"
#include "ooc/shade/strategies/strategy.h"
#include "strategy_internal.h"

namespace ooc::shade {

namespace {

// NAIVEONE with submatrix_first, NAIVETWO without: the two differ only in which list the inner
// loop exhausts. `current` follows the last appended vertex ("we replace u_ij with the new
// vertex"), so the outer step leaves from the blocks that are actually in core.
std::vector<std::uint32_t> Naive(const TravelGraph& graph, const StrategyParams& params,
                                 bool submatrix_first) {
  detail::UnvisitedList unvisited(graph, params.seed);
  std::vector<std::uint32_t> path;
  path.reserve(graph.vertex_count());
  auto inner = [&](std::uint32_t v) {
    const TravelVertex& t = graph.vertices[v];
    return submatrix_first ? unvisited.ShortestEdgeInSubmatrix(t.submatrix)
                           : unvisited.ShortestEdgeInMeshBlock(t.mesh_block);
  };
  auto outer = [&](std::uint32_t v) {
    const TravelVertex& t = graph.vertices[v];
    return submatrix_first ? unvisited.ShortestEdgeInMeshBlock(t.mesh_block)
                           : unvisited.ShortestEdgeInSubmatrix(t.submatrix);
  };
  constexpr std::uint32_t kNone = detail::UnvisitedList::kNone;
  // The paper's loop ends at NULL; we restart from RANDOM until unvisited_list is empty.
  for (std::uint32_t u = unvisited.Random(); u != kNone; u = unvisited.Random()) {
    while (u != kNone) {
      path.push_back(u);
      unvisited.Remove(u);
      std::uint32_t current = u;
      for (std::uint32_t n = inner(current); n != kNone; n = inner(current)) {
        path.push_back(n);
        unvisited.Remove(n);
        current = n;
      }
      u = outer(current);
    }
  }
  return path;
}

}  // namespace

std::vector<std::uint32_t> NaiveOne(const TravelGraph& graph, const StrategyParams& params) {
  return Naive(graph, params, /*submatrix_first=*/true);
}

std::vector<std::uint32_t> NaiveTwo(const TravelGraph& graph, const StrategyParams& params) {
  return Naive(graph, params, /*submatrix_first=*/false);
}

}  // namespace ooc::shade
