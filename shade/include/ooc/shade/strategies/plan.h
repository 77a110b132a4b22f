// `ooc-shade plan`: what each traversal strategy would load at a device budget, without
// shading. Render builds the view's travel graph exactly as for a render (the device's buffer
// sizes, the reserve, BUILDGRAPH), then PlanRecord runs each strategy's search and the buffer
// simulator (exact: it replays the scheduler) under both evictions. A script picks a strategy
// or a budget from it in seconds instead of rendering each (docs/strategies.md).
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <span>
#include <vector>

#include "ooc/shade/core/buffer_simulator.h"
#include "ooc/shade/core/travel_graph.h"
#include "ooc/shade/strategies/strategy.h"

namespace ooc::shade {

// The plan record for `graph` at params.buffer (budget, reserve, prefetch, eviction):
//   "budget_bytes", "reserve_bytes", "unique_bytes" (every block once), "min_budget_bytes",
//   "eviction" (the one the searches judge paths by), "graph": counts and bytes (vertices,
//   submatrices, light and mesh blocks, light / mesh / state bytes, mesh blocks per submatrix:
//   median, 90th percentile, max),
//   "strategies": per strategy {"strategy", "chosen" (auto resolved), "search_s",
//   "predicted_bytes": {"min", "lru"}, "amplification": {"min", "lru"} (/ unique_bytes)},
//   a prediction null where the scheduler's budget check would reject the path; with `carried`
//   also "predicted_bytes_from_empty": {"min", "lru"}, the same path from an empty device;
//   an auto row also "auto": what its rule decided and why (AutoDecision).
// Throws kResourceLimit when the budget cannot hold the largest vertex (as render does).
// `carried`: with several sample windows, one entry per strategy, in: the blocks the previous
// window left resident under each eviction (empty for the first), out: those this one leaves
// (PredictPathByEviction), so that the windows' predictions chain as the render's scheduler runs.
struct CarriedByEviction;
nlohmann::json PlanRecord(const TravelGraph& graph, const StrategyParams& params,
                          std::span<const Strategy> strategies,
                          std::vector<CarriedByEviction>* carried = nullptr);

// A path's prediction under each eviction, which the render's stats and the plan both report.
struct PredictionByEviction {
  std::optional<SimulationStats> min, lru;  // nullopt: the scheduler would reject the path
  const std::optional<SimulationStats>& of(Eviction e) const { return e == Eviction::kMin ? min : lru; }
};
// The block keys resident at the end of a window under each eviction (BufferSimulator::ResidentKeys).
struct CarriedByEviction {
  std::vector<std::uint32_t> min, lru;
};
// PredictPath under kMin and under kLru (options.eviction is ignored). With `carried`, each
// starts from the blocks in carried->min / carried->lru and leaves there what it ends with.
PredictionByEviction PredictPathByEviction(const TravelGraph& graph, std::span<const std::uint32_t> path,
                                           const BufferSimulatorOptions& options,
                                           CarriedByEviction* carried = nullptr);
// {"min": bytes, "lru": bytes}, null where the path is rejected.
nlohmann::json PredictedBytesJson(const PredictionByEviction& p);

// Parses --strategies: a comma-separated list of ParseStrategy names ("all": every strategy
// and auto). Throws kBadArguments naming the bad entry.
std::vector<Strategy> ParseStrategyList(std::string_view list);

}  // namespace ooc::shade
