// `ooc-shade plan`: what each traversal strategy would load at a device budget, without
// shading. Render builds the view's travel graph exactly as for a render (the device's buffer
// sizes, the reserve, BUILDGRAPH), then PlanRecord runs each strategy's search and the buffer
// simulator (exact: it replays the scheduler) under both evictions. A script picks a strategy
// or a budget from it in seconds instead of rendering each (docs/strategies.md).
#pragma once

#include <span>

#include <nlohmann/json.hpp>

#include "ooc/shade/strategy.h"
#include "ooc/shade/travel_graph.h"

namespace ooc::shade {

// The plan record for `graph` at params.buffer (budget, reserve, prefetch, eviction):
//   "budget_bytes", "reserve_bytes", "unique_bytes" (every block once), "min_budget_bytes",
//   "eviction" (the one the searches judge paths by), "graph": counts and bytes (vertices,
//   submatrices, light and mesh blocks, light / mesh / state bytes, mesh blocks per submatrix:
//   median, 90th percentile, max),
//   "strategies": per strategy {"strategy", "chosen" (auto resolved), "search_s",
//   "predicted_bytes": {"min", "lru"}, "amplification": {"min", "lru"} (/ unique_bytes)},
//   a prediction null where the scheduler's budget check would reject the path.
// Throws kResourceLimit when the budget cannot hold the largest vertex (as render does).
nlohmann::json PlanRecord(const TravelGraph& graph, const StrategyParams& params, std::span<const Strategy> strategies);

// Parses --strategies: a comma-separated list of ParseStrategy names ("all": every strategy
// and auto). Throws kBadArguments naming the bad entry.
std::vector<Strategy> ParseStrategyList(std::string_view list);

}  // namespace ooc::shade
