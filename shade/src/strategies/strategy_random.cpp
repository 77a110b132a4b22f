// The random order: the benchmark's I/O baseline (bench/strategy_bench.py), not a strategy of
// the paper. Each step takes a uniformly random unvisited vertex. A plain random permutation
// would keep almost every submatrix's state alive at once and fail the scheduler's budget check,
// so, like local and ant, it takes only vertices BufferSimulator::CanSwapIn allows: a draw that
// fails is redrawn a few times, then the step takes a random unvisited vertex of a random open
// submatrix (those always pass). O(V) expected, plus the simulator.
#include <vector>

#include "ooc/format/error.h"
#include "ooc/shade/core/buffer_simulator.h"
#include "ooc/shade/strategies/strategy.h"
#include "strategy_internal.h"

namespace ooc::shade {

std::vector<std::uint32_t> RandomOrder(const TravelGraph& graph, const StrategyParams& params) {
  const std::uint32_t n = graph.vertex_count();
  if (n == 0) return {};
  BufferSimulator sim(graph, detail::SearchSimulatorOptions(params));
  detail::UnvisitedList unvisited(graph, params.seed);
  std::uint64_t rng = params.seed ^ 0x5DEECE66Dull;
  constexpr int kRedraws = 4;
  std::vector<std::uint32_t> pool;
  while (!unvisited.empty()) {
    std::uint32_t v = unvisited.Random();
    for (int k = 0; k < kRedraws && !sim.CanSwapIn(v); ++k) v = unvisited.Random();
    if (!sim.CanSwapIn(v)) {
      const auto open = sim.open_submatrices();
      OOC_CHECK(!open.empty());  // with none open every vertex passes
      const std::uint32_t i = open[std::size_t(((detail::NextRandom(rng) >> 32) * open.size()) >> 32)];
      pool.clear();
      for (std::uint32_t c : graph.VerticesOfSubmatrix(i))
        if (!unvisited.visited(c)) pool.push_back(c);
      OOC_CHECK(!pool.empty());
      v = pool[std::size_t(((detail::NextRandom(rng) >> 32) * pool.size()) >> 32)];
    }
    sim.SwapIn(v);
    unvisited.Remove(v);
  }
  return sim.path();
}

}  // namespace ooc::shade
