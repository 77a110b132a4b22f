// ANTCOLONY (Algorithm 6 of the paper) and DIVIDEINTOSUBGRAPH.
#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <set>
#include <vector>

#include "../../src/strategies/strategy_internal.h"
#include "ooc/shade/core/block_residency.h"
#include "ooc/shade/core/buffer_simulator.h"
#include "ooc/shade/strategies/strategy.h"
#include "strategy_test_graphs.h"

namespace ooc::shade {
namespace {

using testing::CoherentGraph;
using testing::IsPermutation;

StrategyParams Params(const TravelGraph& g, std::uint64_t seed, double fraction) {
  StrategyParams p;
  p.seed = seed;
  p.buffer.budget_bytes = std::max<std::uint64_t>(std::uint64_t(fraction * double(g.TotalBlockBytes())),
                                                  2 * BlockResidency::LargestVertexNeed(g, 0));
  p.buffer.max_prefetch_vertices = 8;
  p.ants = 4;
  p.ant_iterations = 3;
  p.subgraph_size = 32;
  return p;
}

TEST(DivideIntoSubgraph, CoversThePathInOrderWithoutSplittingSmallSubmatrices) {
  const TravelGraph g = CoherentGraph(200, 30, 12, 1);
  const auto order = NaiveOne(g, {1});
  for (std::uint32_t size : {2u, 5u, 16u, 64u}) {
    const auto subgraphs = DivideIntoSubgraph(g, order, size);
    std::vector<std::uint32_t> joined;
    for (const auto& s : subgraphs) {
      EXPECT_FALSE(s.empty());
      EXPECT_LE(s.size(), size);
      joined.insert(joined.end(), s.begin(), s.end());
    }
    EXPECT_EQ(joined, order) << "naive1 keeps each submatrix consecutive, so the subgraphs are pieces of it";
    // A submatrix that fits is in one subgraph; a larger one is in subgraphs of its own.
    std::vector<std::set<std::size_t>> where(g.submatrix_count());
    for (std::size_t k = 0; k < subgraphs.size(); ++k)
      for (std::uint32_t v : subgraphs[k]) where[g.vertices[v].submatrix].insert(k);
    for (std::uint32_t i = 0; i < g.submatrix_count(); ++i) {
      if (g.VerticesOfSubmatrix(i).size() <= size) {
        EXPECT_EQ(where[i].size(), 1u) << "submatrix " << i << " split at size " << size;
      } else {
        for (std::size_t k : where[i])
          for (std::uint32_t v : subgraphs[k]) EXPECT_EQ(g.vertices[v].submatrix, i);
      }
    }
  }
  // An order that interleaves submatrices keeps its order inside a subgraph, and a submatrix
  // still goes whole into one.
  const TravelGraph small =
      BuildGraph(std::vector<TravelVertex>{{0, 0}, {1, 0}, {0, 1}, {1, 1}}, {1, 1}, {0, 0}, {1, 1});
  const std::vector<std::uint32_t> interleaved = {0, 1, 2, 3};  // submatrices 0, 1, 0, 1
  EXPECT_EQ(DivideIntoSubgraph(small, interleaved, 4),
            (std::vector<std::vector<std::uint32_t>>{{0, 1, 2, 3}}));
  EXPECT_EQ(DivideIntoSubgraph(small, interleaved, 2),
            (std::vector<std::vector<std::uint32_t>>{{0, 2}, {1, 3}}));
  EXPECT_EQ(DivideIntoSubgraph(small, interleaved, 1),
            (std::vector<std::vector<std::uint32_t>>{{0}, {2}, {1}, {3}}));
}

TEST(StrategyAnt, APermutationThatFitsTheBudget) {
  for (std::uint32_t seed = 1; seed <= 4; ++seed) {
    const TravelGraph g = CoherentGraph(60 + 40 * seed, 6 + 3 * seed, 6, 10 + seed, 200);
    for (double fraction : {2.0, 0.125, 0.0625}) {
      const StrategyParams p = Params(g, seed, fraction);
      const auto path = AntColony(g, p);
      EXPECT_TRUE(IsPermutation(g, path));
      EXPECT_TRUE(PredictPath(g, path, p.buffer).has_value()) << "the scheduler would reject the path";
    }
  }
  const TravelGraph empty = BuildGraph(std::vector<TravelVertex>{}, {}, {}, {});
  EXPECT_TRUE(AntColony(empty, {}).empty());
}

// The ants of one iteration run on threads; the path must not depend on how many. From
// naive1's order (one fixed path), which the ants improve on this graph, so that a different
// seed gives a different path (from the best deterministic order, sweep's here, ant keeps that
// order whatever the seed).
TEST(StrategyAnt, DeterministicForASeedWhateverTheThreadCount) {
  const TravelGraph g = CoherentGraph(300, 40, 8, 21);
  StrategyParams p = Params(g, 42, 0.0625);
  p.ants = 6;
  p.threads = 1;
  const std::vector<std::uint32_t> order = NaiveOne(g, p);
  const auto one = detail::AntColonyFrom(g, p, order);
  EXPECT_EQ(AntColony(g, p), AntColony(g, p));
  for (std::uint32_t threads : {2u, 3u, 6u}) {
    p.threads = threads;
    EXPECT_EQ(detail::AntColonyFrom(g, p, order), one) << threads << " threads";
    EXPECT_EQ(AntColony(g, p), AntColony(g, p));
  }
  bool differs = false;
  for (std::uint64_t seed = 43; seed < 48 && !differs; ++seed) {
    p.seed = seed;
    differs = detail::AntColonyFrom(g, p, order) != one;
  }
  EXPECT_TRUE(differs) << "the seed must reach the ants";
}

// Each subgraph keeps the cheaper of its division order (local's) and the ants' best, so the
// colony never does worse than naive1 here, and more ants or iterations never hurt on the same
// seed by much: the minimum only gets better subgraph by subgraph.
TEST(StrategyAnt, NeverPredictsMoreThanNaive1OnCoherentGraphs) {
  int strictly_better = 0;
  for (std::uint32_t seed = 1; seed <= 4; ++seed) {
    const TravelGraph g = CoherentGraph(300, 50, 8, 60 + seed);
    const StrategyParams p = Params(g, seed, 0.0625);
    const auto naive1 = PredictPath(g, NaiveOne(g, p), p.buffer);
    const auto ant = PredictPath(g, AntColony(g, p), p.buffer);
    const auto random = PredictPath(g, RandomOrder(g, p), p.buffer);
    ASSERT_TRUE(naive1 && ant && random);
    EXPECT_LE(ant->bytes_loaded, naive1->bytes_loaded) << "seed " << seed;
    EXPECT_LT(2 * ant->bytes_loaded, random->bytes_loaded) << "seed " << seed;
    strictly_better += ant->bytes_loaded < naive1->bytes_loaded;
  }
  EXPECT_GT(strictly_better, 0);
}

// A subgraph's result is never worse than its division order from the same buffer state: with
// one subgraph holding the whole graph, the colony never loads more than that order.
TEST(StrategyAnt, OneSubgraphNeverLoadsMoreThanItsDivisionOrder) {
  for (std::uint32_t seed = 1; seed <= 4; ++seed) {
    const TravelGraph g = CoherentGraph(40, 10, 5, 80 + seed);
    StrategyParams p = Params(g, seed, 0.125);
    p.subgraph_size = 4096;
    const auto division = LocalSearch(g, p);
    const auto d = DivideIntoSubgraph(g, division, p.subgraph_size);
    ASSERT_EQ(d.size(), 1u);
    const auto reference = PredictPath(g, d[0], p.buffer);
    const auto ant = PredictPath(g, AntColony(g, p), p.buffer);
    ASSERT_TRUE(reference && ant);
    EXPECT_LE(ant->bytes_loaded, reference->bytes_loaded) << "seed " << seed;
  }
}

// --ant-max-steps (strategy_ant.cpp): a cap on the ants' draws. No cap, or one above every
// draw, gives the uncapped path; a cap below the first iteration keeps every subgraph's division
// order (the best path so far), so the path is naive1's order itself (the order naive1 keeps
// each submatrix consecutive in is cut into consecutive subgraphs); one in between stops part
// way, and each of them fits the budget and never predicts more than the order.
TEST(StrategyAnt, AStepCapKeepsTheBestPathSoFar) {
  const TravelGraph g = CoherentGraph(120, 24, 6, 7, 50, 2);
  StrategyParams p = Params(g, 3, 0.125);
  const std::vector<std::uint32_t> order = NaiveOne(g, p);
  const auto uncapped = detail::AntColonyFrom(g, p, order);
  std::uint64_t all_steps = 0;
  for (const auto& s : DivideIntoSubgraph(g, order, p.subgraph_size))
    if (s.size() > 1) all_steps += std::uint64_t(p.ants) * p.ant_iterations * s.size() * s.size();
  const auto ordered = PredictPath(g, order, p.buffer);
  ASSERT_TRUE(ordered.has_value());
  for (std::uint64_t cap : {std::uint64_t{1}, all_steps / 3, all_steps, 10 * all_steps}) {
    p.ant_max_steps = cap;
    const auto path = detail::AntColonyFrom(g, p, order);
    ASSERT_TRUE(IsPermutation(g, path)) << cap;
    const auto predicted = PredictPath(g, path, p.buffer);
    ASSERT_TRUE(predicted.has_value()) << cap;
    EXPECT_LE(predicted->bytes_loaded, ordered->bytes_loaded) << cap;
    EXPECT_EQ(path, detail::AntColonyFrom(g, p, order)) << "deterministic, cap " << cap;
    if (cap >= all_steps) EXPECT_EQ(path, uncapped) << cap;
    if (cap == 1) EXPECT_EQ(path, order) << "no iteration ran: the division order everywhere";
    if (cap == all_steps / 3) EXPECT_NE(path, order) << "a third of the draws found something";
  }
}

}  // namespace
}  // namespace ooc::shade
