// SEARCHTRAVELPATH: the strategy names, the auto rule and the dispatch to each strategy.
#include "ooc/shade/strategies/strategy.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "ooc/format/error.h"
#include "strategy_internal.h"

namespace ooc::shade {
namespace detail {

std::uint64_t LocalWork(const TravelGraph& graph, const SimulationStats& naive) {
  const std::uint64_t listed = graph.mesh_vertices.size();
  const std::uint64_t per_block = graph.mesh_block_count() == 0 ? 0 : listed / graph.mesh_block_count();
  return (naive.loads + naive.evictions) * per_block + graph.vertex_count();
}

PredictedPath BestDeterministicPath(const TravelGraph& graph, const StrategyParams& params) {
  const BufferSimulatorOptions options = SimulatorOptions(params);
  PredictedPath best;
  best.path = NaiveOne(graph, params);
  best.strategy = Strategy::kNaive1;
  const std::optional<SimulationStats> naive = PredictPath(graph, best.path, options);
  OOC_CHECK(naive.has_value());
  best.bytes = naive->bytes_loaded;
  best.local_work = LocalWork(graph, *naive);
  best.local_ran = best.local_work <= params.auto_local_work_limit;
  if (best.local_ran) {
    // local wins a tie with naive1.
    std::vector<std::uint32_t> local = LocalSearch(graph, params);
    const std::optional<SimulationStats> predicted = PredictPath(graph, local, options);
    OOC_CHECK(predicted.has_value());
    if (predicted->bytes_loaded <= best.bytes) {
      best.path = std::move(local);
      best.strategy = Strategy::kLocal;
      best.bytes = predicted->bytes_loaded;
    }
  }
  // Sweep keeps only a path the simulator accepted, and says what it predicted for it.
  std::uint64_t swept = 0;
  std::vector<std::uint32_t> sweep = Sweep(graph, params, &swept);
  if (swept < best.bytes) {
    best.path = std::move(sweep);
    best.strategy = Strategy::kSweep;
    best.bytes = swept;
  }
  return best;
}

}  // namespace detail

namespace {

// "--FLAG 'NAME': unknown; expected a, b or c", the names from a choice table.
template <typename Table>
[[noreturn]] void ThrowUnknownName(const char* flag, std::string_view name, const Table& table) {
  std::string expected;
  for (std::size_t i = 0; i < std::size(table); ++i)
    expected += std::string(i == 0 ? "" : i + 1 == std::size(table) ? " or " : ", ") + table[i].name;
  ThrowBadArguments(std::string(flag) + " '" + std::string(name) + "': unknown; expected " + expected);
}

}  // namespace

Strategy ParseStrategy(std::string_view name) {
  for (const StrategyChoice& c : kStrategyChoices)
    if (name == c.name) return c.value;
  ThrowUnknownName("--strategy", name, kStrategyChoices);
}

const char* StrategyName(Strategy strategy) {
  for (const StrategyChoice& c : kStrategyChoices)
    if (c.value == strategy) return c.name;
  return "unknown";
}

LocalCost ParseLocalCost(std::string_view name) {
  for (const LocalCostChoice& c : kLocalCostChoices)
    if (name == c.name) return c.value;
  ThrowUnknownName("--local-cost", name, kLocalCostChoices);
}

const char* LocalCostName(LocalCost cost) {
  for (const LocalCostChoice& c : kLocalCostChoices)
    if (c.value == cost) return c.name;
  return "unknown";
}

// The auto rule, measured with bench/strategy_bench.py (docs/strategies.md): the simulator's
// prediction is exact, so of the three fast strategies (naive1, local, sweep) the one predicted
// to load less is taken — local on most budgets, naive1 where the budget holds little more than
// one vertex (a submatrix at a time is then the best order), sweep where submatrices touch more
// mesh blocks than the budget holds; where that still loads well above the compulsory, ant may
// cut the I/O further, when its search is short enough: its predicted steps (ANTCOLONY draws
// from up to subgraph_size candidates per step, one step per vertex, per ant and iteration:
// vertices x ants x iterations x min(subgraph_size, vertices)) are at most kAutoAntMaxSteps.
// At about 250 ns a step on this 2-core VM (docs/bench-render.md: the museum's 108,234 vertices
// took 111 s of search), that caps ant's search near 5 s; the museum's graphs fall to the
// deterministic paths.
constexpr double kAutoAntAboveAmplification = 1.5;
constexpr std::uint64_t kAutoAntMaxSteps = 20'000'000;

namespace {

// The auto rule on BestDeterministicPath's result.
AutoDecision AutoChoice(const TravelGraph& graph, const StrategyParams& params,
                        const detail::PredictedPath& best) {
  const double unique = double(std::max<std::uint64_t>(1, graph.TotalBlockBytes()));
  AutoDecision d;
  d.deterministic = best.strategy;
  d.amplification = double(best.bytes) / unique;
  const std::uint64_t v = graph.vertex_count();
  d.ant_steps = v * params.ants * params.ant_iterations * std::min<std::uint64_t>(params.subgraph_size, v);
  d.ant_step_limit = kAutoAntMaxSteps;
  d.local_work = best.local_work;
  d.local_work_limit = params.auto_local_work_limit;
  d.local_ran = best.local_ran;
  d.candidates_rule = best.local_ran ? "naive1, local and sweep: local's predicted work within the limit"
                                     : "naive1 and sweep: local's predicted work above the limit";
  if (d.amplification <= kAutoAntAboveAmplification) {
    d.pick = best.strategy;
    d.rule = "deterministic path within 1.5x of the compulsory I/O";
  } else if (d.ant_steps > kAutoAntMaxSteps) {
    d.pick = best.strategy;
    d.rule = "above 1.5x, but ant's search steps are above the limit";
  } else {
    d.pick = Strategy::kAnt;
    d.rule = "above 1.5x and ant's search steps within the limit";
  }
  return d;
}

}  // namespace

Strategy ResolveStrategy(Strategy strategy, const TravelGraph& graph, const StrategyParams& params) {
  if (strategy != Strategy::kAuto) return strategy;
  if (graph.vertex_count() == 0) return Strategy::kLocal;
  return AutoChoice(graph, params, detail::BestDeterministicPath(graph, params)).pick;
}

void ValidateStrategyParams(const StrategyParams& p) {
  auto bad = [](const char* flag, const std::string& why) {
    ThrowBadArguments(std::string(flag) + ": " + why);
  };
  if (p.ants < 1) bad("--ants", "must be at least 1");
  if (p.ant_iterations < 1) bad("--ant-iterations", "must be at least 1");
  if (p.subgraph_size < 2 || p.subgraph_size > 4096) bad("--subgraph-size", "must be in [2, 4096]");
  auto non_negative = [&](const char* flag, double x) {
    if (!std::isfinite(x) || x < 0) bad(flag, "must be finite and >= 0");
  };
  non_negative("--alpha", p.alpha);
  non_negative("--beta", p.beta);
  non_negative("--theta", p.theta);
  non_negative("--gamma", p.gamma);
  if (!std::isfinite(p.evaporation) || p.evaporation < 0 || p.evaporation > 1)
    bad("--evaporation", "must be in [0, 1]");
}

std::vector<std::uint32_t> SearchTravelPath(const TravelGraph& graph, Strategy strategy,
                                            const StrategyParams& params, Strategy* chosen,
                                            AutoDecision* decision) {
  if (strategy == Strategy::kAuto && graph.vertex_count() > 0) {
    detail::PredictedPath best = detail::BestDeterministicPath(graph, params);
    const AutoDecision d = AutoChoice(graph, params, best);
    const Strategy pick = d.pick;
    if (chosen) *chosen = pick;
    if (decision) *decision = d;
    return pick == Strategy::kAnt ? detail::AntColonyFrom(graph, params, std::move(best.path))
                                  : std::move(best.path);
  }
  const Strategy resolved = ResolveStrategy(strategy, graph, params);
  if (chosen) *chosen = resolved;
  switch (resolved) {
    case Strategy::kNaive1:
      return NaiveOne(graph, params);
    case Strategy::kNaive2:
      return NaiveTwo(graph, params);
    case Strategy::kMst:
      return Mst(graph, params);
    case Strategy::kLocal:
      return LocalSearch(graph, params);
    case Strategy::kAnt:
      return AntColony(graph, params);
    case Strategy::kSweep:
      return Sweep(graph, params);
    case Strategy::kRandom:
      return RandomOrder(graph, params);
    case Strategy::kAuto:
      break;
  }
  OOC_CHECK(false);
  return {};
}

}  // namespace ooc::shade
