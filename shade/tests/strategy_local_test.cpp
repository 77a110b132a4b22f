// The buffer simulator (buffer_simulator.h) against the real scheduler, LOCALSEARCH (Algorithm 5
// of the paper) and the random baseline, plus what strategy.cpp adds for them (parsing,
// parameters, auto).
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <ctime>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "ooc/format/error.h"
#include "ooc/shade/core/block_residency.h"
#include "ooc/shade/core/buffer_simulator.h"
#include "ooc/shade/core/scheduler.h"
#include "ooc/shade/strategies/strategy.h"
#include "strategy_test_graphs.h"

namespace ooc::shade {
namespace {

using testing::CoherentGraph;
using testing::IsPermutation;
using testing::NullBackend;

std::uint64_t Budget(const TravelGraph& g, double fraction, std::uint64_t reserve) {
  return reserve + std::max<std::uint64_t>(std::uint64_t(fraction * double(g.TotalBlockBytes())),
                                           BlockResidency::LargestVertexNeed(g, 0) * 2);
}

StrategyParams Params(std::uint64_t seed, std::uint64_t budget, std::uint64_t reserve,
                      std::uint32_t prefetch = 8) {
  StrategyParams p;
  p.seed = seed;
  p.buffer = {budget, reserve, prefetch};
  return p;
}

// The simulator's prediction equals what Scheduler::Run does, load for load, for every strategy
// and budget, with and without a prefetch limit, under both evictions.
class PredictsExactly : public ::testing::TestWithParam<Eviction> {};
INSTANTIATE_TEST_SUITE_P(BufferSimulator, PredictsExactly, ::testing::Values(Eviction::kLru, Eviction::kMin),
                         [](const auto& info) { return std::string(EvictionName(info.param)); });

TEST_P(PredictsExactly, WhatTheSchedulerLoads) {
  const Eviction eviction = GetParam();
  int compared = 0, with_evictions = 0, shared = 0;
  for (std::uint32_t seed = 1; seed <= 4; ++seed) {
    // Seeds 3 and 4: submatrices sharing light blocks, each loaded once for all of them.
    const TravelGraph g = CoherentGraph(120, 30, 5, seed, 50, seed >= 3 ? 4 : 1);
    shared += g.light_block_count() < g.submatrix_count();
    for (double fraction : {1.5, 0.25, 0.125, 0.0625}) {
      for (std::uint32_t prefetch : {0u, 1u, 8u}) {
        const std::uint64_t reserve = 300;
        StrategyParams p = Params(seed, Budget(g, fraction, reserve), reserve, prefetch);
        p.buffer.eviction = eviction;
        for (Strategy s : {Strategy::kNaive1, Strategy::kNaive2, Strategy::kMst, Strategy::kLocal,
                           Strategy::kSweep, Strategy::kRandom}) {
          const auto path = SearchTravelPath(g, s, p);
          const auto predicted = PredictPath(g, path, p.buffer);
          NullBackend backend;
          SchedulerOptions options{p.buffer.budget_bytes, reserve, nullptr, prefetch, eviction};
          std::optional<SchedulerStats> real;
          try {
            real = OutOfCoreShading(g, path, backend, options);
          } catch (const Error& e) {
            EXPECT_EQ(e.code(), ExitCode::kResourceLimit);
          }
          ASSERT_EQ(predicted.has_value(), real.has_value())
              << StrategyName(s) << ": the simulator and the scheduler disagree on whether the path fits";
          if (!real) continue;
          EXPECT_EQ(predicted->bytes_loaded, real->residency.bytes_loaded)
              << StrategyName(s) << " " << fraction;
          EXPECT_EQ(predicted->loads, real->residency.loads) << StrategyName(s);
          EXPECT_EQ(predicted->evictions, real->residency.evictions) << StrategyName(s);
          EXPECT_EQ(predicted->peak_bytes, real->residency.peak_bytes) << StrategyName(s);
          ++compared;
          with_evictions += real->residency.evictions > 0;
        }
      }
    }
  }
  EXPECT_GT(compared, 100);
  EXPECT_GT(with_evictions, 50) << "the comparison must cover eviction";
  EXPECT_EQ(shared, 2);
}

// The in-core vertex counts behind Algorithm 5's DISTANCE sums agree with a direct sum, and an
// in-core vertex has both blocks in core.
TEST(BufferSimulator, DistanceSumIsTheSumOverInCoreVertices) {
  for (std::uint32_t share : {1u, 4u}) {
    SCOPED_TRACE(share);
    const TravelGraph g = CoherentGraph(80, 20, 5, 4, 50, share);
    const std::uint64_t reserve = 100;
    BufferSimulator sim(g, {Budget(g, 0.125, reserve), reserve, 8});
    const auto path = SearchTravelPath(g, Strategy::kNaive1, Params(4, 0, 0));
    std::size_t checks = 0;
    bool some_left = false;
    for (std::size_t k = 0; k < path.size(); ++k) {
      sim.SwapIn(path[k]);
      if (k % 7 != 0) continue;
      std::vector<std::uint32_t> w;
      for (std::uint32_t v = 0; v < g.vertex_count(); ++v) {
        if (!sim.InCoreVertex(v)) continue;
        w.push_back(v);
        BlockId b[2];
        for (int q = 0, n = g.BlocksOf(v, b); q < n; ++q) EXPECT_TRUE(sim.in_core(b[q]));
      }
      ASSERT_EQ(w.size(), sim.in_core_vertex_count());
      some_left |= w.size() < k + 1;
      for (std::uint32_t c = 0; c < g.vertex_count(); c += 5) {
        if (sim.swapped(c)) continue;
        double direct = 0;
        for (std::uint32_t u : w) direct += double(g.EdgeWeight(u, c));
        EXPECT_DOUBLE_EQ(sim.DistanceSum(c), direct);
        ++checks;
      }
    }
    EXPECT_GT(checks, 100u);
    EXPECT_TRUE(some_left) << "evictions must take vertices out of the in-core set";
  }
}

TEST(BufferSimulator, RollbackReturnsToTheCheckpointExactly) {
  const TravelGraph g = CoherentGraph(60, 15, 4, 5);
  const std::uint64_t reserve = 100;
  const BufferSimulatorOptions o{Budget(g, 0.125, reserve), reserve, 8};
  const auto path = SearchTravelPath(g, Strategy::kNaive1, Params(5, 0, 0));
  const std::size_t half = path.size() / 2;
  BufferSimulator sim(g, o), reference(g, o);
  for (std::size_t k = 0; k < half; ++k) {
    sim.SwapIn(path[k]);
    reference.SwapIn(path[k]);
  }
  sim.Checkpoint();
  for (int round = 0; round < 3; ++round) {
    // A different continuation each round, then back.
    auto rest = std::vector<std::uint32_t>(path.begin() + half, path.end());
    std::mt19937 rng(round);
    std::shuffle(rest.begin(), rest.end(), rng);
    for (std::uint32_t v : rest) {
      if (!sim.FitsNow(v)) break;
      sim.SwapIn(v);
    }
    sim.Rollback();
    EXPECT_EQ(sim.swapped_count(), half);
    EXPECT_EQ(sim.stats().bytes_loaded, reference.stats().bytes_loaded);
  }
  sim.EndCheckpoint();
  for (std::size_t k = half; k < path.size(); ++k) {
    EXPECT_EQ(sim.SwapIn(path[k]), reference.SwapIn(path[k])) << "step " << k;
  }
  EXPECT_EQ(sim.stats().bytes_loaded, reference.stats().bytes_loaded);
  EXPECT_EQ(sim.stats().evictions, reference.stats().evictions);
  EXPECT_EQ(sim.stats().peak_bytes, reference.stats().peak_bytes);
}

TEST(BufferSimulator, BudgetBelowTheLargestVertexFailsUpFront) {
  const TravelGraph g = BuildGraph(std::vector<TravelVertex>{{0, 0}, {1, 0}}, {100, 200}, {10, 10}, {50});
  try {
    BufferSimulator sim(g, {200, 10, 0});
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kResourceLimit);
    EXPECT_NE(std::string(e.what()).find("--device-budget"), std::string::npos);
  }
  EXPECT_NO_THROW(BufferSimulator(g, {270, 10, 0}));
}

TEST(StrategyLocal, EveryCostReturnsAPermutationThatFitsTheBudget) {
  for (std::uint32_t seed = 1; seed <= 4; ++seed) {
    const TravelGraph g = CoherentGraph(50 + 30 * seed, 5 + 4 * seed, 5, 10 + seed, 200);
    for (LocalCost cost : {LocalCost::kBuffer, LocalCost::kDistance}) {
      for (double fraction : {2.0, 0.125}) {
        StrategyParams p = Params(seed, Budget(g, fraction, 0), 0);
        p.local_cost = cost;
        const auto path = LocalSearch(g, p);
        EXPECT_TRUE(IsPermutation(g, path)) << "seed " << seed;
        EXPECT_TRUE(PredictPath(g, path, p.buffer).has_value()) << "the scheduler would reject the path";
      }
    }
  }
  const TravelGraph empty = BuildGraph(std::vector<TravelVertex>{}, {}, {}, {});
  EXPECT_TRUE(LocalSearch(empty, {}).empty());
}

TEST(StrategyLocal, DeterministicForASeed) {
  const TravelGraph g = CoherentGraph(300, 40, 6, 21);
  for (LocalCost cost : {LocalCost::kBuffer, LocalCost::kDistance}) {
    StrategyParams p = Params(42, Budget(g, 0.125, 0), 0);
    p.local_cost = cost;
    const auto a = LocalSearch(g, p);
    EXPECT_EQ(a, LocalSearch(g, p));
    bool differs = false;
    for (std::uint64_t seed = 43; seed < 48 && !differs; ++seed) {
      p.seed = seed;
      differs = LocalSearch(g, p) != a;
    }
    EXPECT_TRUE(differs) << "the seed must reach RANDOM";
  }
}

// With room for every state the candidate restriction of strategy_local.cpp is exact: each
// step of the distance cost takes a vertex of least DISTANCE sum over all of unvisited_list.
TEST(StrategyLocal, DistanceCostTakesTheMinimumOverAllUnvisitedVertices) {
  for (std::uint32_t seed = 1; seed <= 4; ++seed) {
    // Room for all states; seed 4 shares light blocks between submatrices.
    const TravelGraph g = CoherentGraph(60, 12, 5, 30 + seed, /*state_bytes=*/0, seed == 4 ? 4 : 1);
    StrategyParams p = Params(seed, UINT64_MAX, 0, 8);
    p.buffer.budget_bytes = g.TotalBlockBytes() / 6 + BlockResidency::LargestVertexNeed(g, 0);
    p.local_cost = LocalCost::kDistance;
    const auto path = LocalSearch(g, p);
    BufferSimulator sim(g, p.buffer);
    sim.SwapIn(path[0]);
    for (std::size_t k = 1; k < path.size(); ++k) {
      double least = 1e300;
      for (std::uint32_t c = 0; c < g.vertex_count(); ++c)
        if (!sim.swapped(c)) least = std::min(least, sim.DistanceSum(c));
      EXPECT_EQ(sim.DistanceSum(path[k]), least) << "seed " << seed << " step " << k;
      sim.SwapIn(path[k]);
    }
  }
}

// Two submatrices over three mesh blocks that the buffer cannot hold together. From many starts
// naive1 leaves submatrix A at its largest mesh block, enters B through it and then takes B's
// list in size order, loading both mesh blocks that A's end evicted or is about to; local's
// buffer cost takes B's blocks still in core first and reloads one (423 B against 524 B).
TEST(StrategyLocal, LoadsLessThanNaive1WhereTheBufferMatters) {
  const TravelGraph g = BuildGraph(std::vector<TravelVertex>{{0, 0}, {0, 1}, {0, 2}, {1, 0}, {1, 1}, {1, 2}},
                                   {10, 10}, {0, 0}, {100, 101, 102});
  int strictly_less = 0;
  for (std::uint64_t seed = 1; seed <= 16; ++seed) {
    // Reserve 0, states 0: room for the two light blocks and two mesh blocks.
    const StrategyParams p = Params(seed, 10 + 10 + 101 + 102, 0, 8);
    const auto naive1 = PredictPath(g, SearchTravelPath(g, Strategy::kNaive1, p), p.buffer);
    const auto local = PredictPath(g, SearchTravelPath(g, Strategy::kLocal, p), p.buffer);
    const auto ant = PredictPath(g, SearchTravelPath(g, Strategy::kAnt, p), p.buffer);
    ASSERT_TRUE(naive1 && local && ant);
    EXPECT_LE(local->bytes_loaded, naive1->bytes_loaded) << "seed " << seed;
    EXPECT_LE(ant->bytes_loaded, local->bytes_loaded) << "seed " << seed;
    EXPECT_GE(local->bytes_loaded, 423u) << "every block once plus one mesh block again is the least";
    strictly_less += local->bytes_loaded < naive1->bytes_loaded;
  }
  EXPECT_GE(strictly_less, 4);  // 7 of the 16 starts
}

// On graphs like the renderer's (coherent mesh blocks, a budget of 1/8 of the blocks) local
// never predicts more I/O than naive1, and far less than random order.
TEST(StrategyLocal, NeverPredictsMoreThanNaive1OnCoherentGraphs) {
  for (std::uint32_t seed = 1; seed <= 5; ++seed) {
    const TravelGraph g = CoherentGraph(400, 60, 8, 50 + seed);
    const StrategyParams p = Params(seed, Budget(g, 0.125, 200), 200);
    const auto naive1 = PredictPath(g, SearchTravelPath(g, Strategy::kNaive1, p), p.buffer);
    const auto local = PredictPath(g, SearchTravelPath(g, Strategy::kLocal, p), p.buffer);
    const auto random = PredictPath(g, SearchTravelPath(g, Strategy::kRandom, p), p.buffer);
    ASSERT_TRUE(naive1 && local && random);
    EXPECT_LE(local->bytes_loaded, naive1->bytes_loaded) << "seed " << seed;
    EXPECT_LT(2 * local->bytes_loaded, random->bytes_loaded) << "seed " << seed;
  }
}

TEST(StrategyRandom, APermutationThatFitsTheBudgetAndDependsOnTheSeed) {
  const TravelGraph g = CoherentGraph(200, 30, 6, 7, 300);
  const StrategyParams p = Params(3, Budget(g, 0.0625, 0), 0);
  const auto a = RandomOrder(g, p);
  EXPECT_TRUE(IsPermutation(g, a));
  EXPECT_TRUE(PredictPath(g, a, p.buffer).has_value());
  EXPECT_EQ(a, RandomOrder(g, p));
  StrategyParams q = p;
  q.seed = 4;
  EXPECT_NE(a, RandomOrder(g, q));
}

// 10^5 vertices: 25,000 submatrices of 4 vertices over 8,000 mesh blocks, budget 1/8.
TEST(StrategyLocal, HundredThousandVerticesInAFewSeconds) {
  const TravelGraph g = testing::HundredThousandVertexGraph();
  ASSERT_EQ(g.vertex_count(), 100000u);
  const StrategyParams p = Params(1, g.TotalBlockBytes() / 8, 4096);
  // The process's CPU time, not wall time: ctest runs other tests beside this one on the same
  // cores, which stretches wall time (to 25 s for ant under a loaded -j2 run) but not the work.
  auto cpu_seconds = [] {
    timespec t{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return double(t.tv_sec) + 1e-9 * double(t.tv_nsec);
  };
  for (Strategy s : {Strategy::kLocal, Strategy::kAnt, Strategy::kRandom}) {
    const double start = cpu_seconds();
    const auto path = SearchTravelPath(g, s, p);
    const double seconds = cpu_seconds() - start;
    std::printf("%s: %.2f s CPU\n", StrategyName(s), seconds);
    EXPECT_TRUE(IsPermutation(g, path)) << StrategyName(s);
    // ant runs 8 ants x 4 iterations over every subgraph of 128 vertices on its threads (about
    // 7 s of wall time on 2 cores, the CPU time of both).
    EXPECT_LT(seconds, s == Strategy::kAnt ? 30.0 : 3.0) << StrategyName(s);
  }
}

TEST(StrategyParse, NamesParamsAndAuto) {
  for (Strategy s : {Strategy::kNaive1, Strategy::kNaive2, Strategy::kMst, Strategy::kLocal, Strategy::kAnt,
                     Strategy::kRandom, Strategy::kAuto}) {
    EXPECT_EQ(ParseStrategy(StrategyName(s)), s);
  }
  try {
    ParseStrategy("fastest");
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadArguments);
  }
  EXPECT_NO_THROW(ValidateStrategyParams({}));
  auto rejects = [](auto change, const char* flag) {
    StrategyParams p;
    change(p);
    try {
      ValidateStrategyParams(p);
      ADD_FAILURE() << flag;
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), ExitCode::kBadArguments);
      EXPECT_NE(std::string(e.what()).find(flag), std::string::npos) << e.what();
    }
  };
  rejects([](StrategyParams& p) { p.ants = 0; }, "--ants");
  rejects([](StrategyParams& p) { p.ant_iterations = 0; }, "--ant-iterations");
  rejects([](StrategyParams& p) { p.subgraph_size = 1; }, "--subgraph-size");
  rejects([](StrategyParams& p) { p.alpha = -1; }, "--alpha");
  rejects([](StrategyParams& p) { p.gamma = 1.0 / 0.0; }, "--gamma");
  rejects([](StrategyParams& p) { p.evaporation = 1.5; }, "--evaporation");
  // auto resolves to a concrete strategy, the others stay.
  const TravelGraph g = CoherentGraph(40, 8, 4, 9);
  const StrategyParams p = Params(1, Budget(g, 0.125, 0), 0);
  EXPECT_NE(ResolveStrategy(Strategy::kAuto, g, p), Strategy::kAuto);
  EXPECT_EQ(ResolveStrategy(Strategy::kMst, g, p), Strategy::kMst);
  EXPECT_TRUE(IsPermutation(g, SearchTravelPath(g, Strategy::kAuto, p)));
}

// auto never predicts more I/O than naive1 or local, and ant never more than the order it
// starts from, at budgets from roomy to the least one (where naive1's one submatrix at a time
// tends to win).
TEST(StrategyAuto, NeverLoadsMoreThanNaive1LocalOrSweep) {
  for (std::uint32_t seed = 1; seed <= 3; ++seed) {
    const TravelGraph g = CoherentGraph(80, 16, 4, 50 + seed, 50, seed == 3 ? 4 : 1);
    for (double fraction : {0.5, 0.125, 0.0}) {
      StrategyParams p = Params(seed, Budget(g, fraction, 0), 0, 8);
      if (fraction == 0.0) p.buffer.budget_bytes = BlockResidency::LargestVertexNeed(g, 0);
      auto predict = [&](Strategy s) {
        return PredictPath(g, SearchTravelPath(g, s, p), p.buffer)->bytes_loaded;
      };
      const std::uint64_t best =
          std::min({predict(Strategy::kNaive1), predict(Strategy::kLocal), predict(Strategy::kSweep)});
      EXPECT_LE(predict(Strategy::kAuto), best) << "seed " << seed << " fraction " << fraction;
      EXPECT_LE(predict(Strategy::kAnt), best);
    }
  }
}

// auto's ant rule (strategy.cpp: AutoChoice): ant only where the deterministic path loads above
// 1.5x the compulsory and its predicted search steps (vertices x ants x iterations x
// min(subgraph_size, vertices)) are within the limit; above it auto keeps the deterministic path,
// and says which rule decided.
TEST(StrategyAuto, AntOnlyWhereItsSearchIsShort) {
  // Small: 80 submatrices at the least budget, where the deterministic paths reload blocks.
  const TravelGraph small = CoherentGraph(80, 16, 4, 51, 50, 1);
  StrategyParams p = Params(1, BlockResidency::LargestVertexNeed(small, 0), 0, 8);
  AutoDecision d;
  Strategy chosen = Strategy::kAuto;
  SearchTravelPath(small, Strategy::kAuto, p, &chosen, &d);
  ASSERT_GT(d.amplification, 1.5) << "the test needs a path above 1.5x the compulsory";
  EXPECT_EQ(d.ant_steps, std::uint64_t(small.vertex_count()) * 8 * 4 * std::min(128u, small.vertex_count()));
  EXPECT_LE(d.ant_steps, d.ant_step_limit);
  EXPECT_EQ(chosen, Strategy::kAnt);
  EXPECT_EQ(d.pick, Strategy::kAnt);
  EXPECT_NE(std::string(d.rule).find("within the limit"), std::string::npos) << d.rule;
  // Enough iterations to put ant's steps over the limit: the deterministic path is kept.
  p.ant_iterations = 40 * std::uint32_t(d.ant_step_limit / d.ant_steps + 1);
  SearchTravelPath(small, Strategy::kAuto, p, &chosen, &d);
  EXPECT_GT(d.ant_steps, d.ant_step_limit);
  EXPECT_EQ(chosen, d.deterministic);
  EXPECT_NE(chosen, Strategy::kAnt);
  EXPECT_NE(std::string(d.rule).find("above the limit"), std::string::npos) << d.rule;
  EXPECT_EQ(ResolveStrategy(Strategy::kAuto, small, p), d.deterministic);
}

// auto's candidates by predicted work (strategy.cpp): local runs only where (block loads +
// evictions of naive1's path) x the mean mesh block's vertices + the vertices is within
// auto_local_work_limit; above it auto keeps the better of naive1 and sweep and says so.
TEST(StrategyAuto, LocalOnlyWhereItsPredictedWorkIsWithinTheLimit) {
  const TravelGraph g = CoherentGraph(200, 40, 6, 52, 50, 2);
  StrategyParams p = Params(1, Budget(g, 0.125, 0), 0, 8);
  const auto naive = PredictPath(g, NaiveOne(g, p), p.buffer);
  ASSERT_TRUE(naive.has_value());
  std::uint64_t listed = 0;
  for (std::uint32_t j = 0; j < g.mesh_block_count(); ++j) listed += g.VerticesOfMeshBlock(j).size();
  const std::uint64_t work =
      (naive->loads + naive->evictions) * (listed / g.mesh_block_count()) + g.vertex_count();
  AutoDecision d;
  Strategy chosen = Strategy::kAuto;
  SearchTravelPath(g, Strategy::kAuto, p, &chosen, &d);
  EXPECT_EQ(d.local_work, work);
  EXPECT_TRUE(d.local_ran);
  EXPECT_NE(std::string(d.candidates_rule).find("within the limit"), std::string::npos) << d.candidates_rule;

  p.auto_local_work_limit = work - 1;
  const auto path = SearchTravelPath(g, Strategy::kAuto, p, &chosen, &d);
  EXPECT_FALSE(d.local_ran);
  EXPECT_EQ(d.local_work_limit, work - 1);
  EXPECT_NE(std::string(d.candidates_rule).find("above the limit"), std::string::npos) << d.candidates_rule;
  EXPECT_NE(d.deterministic, Strategy::kLocal);
  // The better of naive1 and sweep (ant may start from it, and never loads more).
  const auto swept = PredictPath(g, Sweep(g, p), p.buffer);
  ASSERT_TRUE(swept.has_value());
  const auto got = PredictPath(g, path, p.buffer);
  ASSERT_TRUE(got.has_value());
  EXPECT_LE(got->bytes_loaded, std::min(naive->bytes_loaded, swept->bytes_loaded));
  EXPECT_DOUBLE_EQ(d.amplification,
                   double(std::min(naive->bytes_loaded, swept->bytes_loaded)) / double(g.TotalBlockBytes()));
}

}  // namespace
}  // namespace ooc::shade
