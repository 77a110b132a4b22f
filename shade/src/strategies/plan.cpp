// `ooc-shade plan` (see plan.h): every strategy's predicted I/O on the view's travel graph.
#include "ooc/shade/strategies/plan.h"

#include <algorithm>
#include <chrono>
#include <optional>
#include <string>

#include "ooc/format/error.h"
#include "ooc/shade/core/block_residency.h"
#include "ooc/shade/core/buffer_simulator.h"
#include "strategy_internal.h"

namespace ooc::shade {
namespace {

nlohmann::json GraphSummary(const TravelGraph& g) {
  std::uint64_t light = 0, mesh = 0, states = 0;
  for (std::uint64_t b : g.light_block_bytes) light += b;
  for (std::uint64_t b : g.mesh_block_bytes) mesh += b;
  for (std::uint64_t b : g.state_bytes) states += b;
  std::vector<std::uint32_t> degree(g.submatrix_count(), 0);
  for (std::uint32_t i = 0; i < g.submatrix_count(); ++i)
    for (std::uint32_t v : g.VerticesOfSubmatrix(i)) degree[i] += g.vertices[v].mesh_block != kNoMeshBlock;
  std::sort(degree.begin(), degree.end());
  auto quantile = [&](double q) {
    return degree.empty() ? 0u : degree[std::size_t(q * double(degree.size() - 1))];
  };
  return {
      {"vertices", g.vertex_count()},
      {"submatrices", g.submatrix_count()},
      {"light_blocks", g.light_block_count()},
      {"mesh_blocks", g.mesh_block_count()},
      {"light_bytes", light},
      {"mesh_bytes", mesh},
      {"state_bytes", states},
      {"mesh_blocks_per_submatrix",
       {{"median", quantile(0.5)}, {"p90", quantile(0.9)}, {"max", degree.empty() ? 0u : degree.back()}}}};
}

nlohmann::json OrNull(const std::optional<SimulationStats>& s) {
  return s ? nlohmann::json(s->bytes_loaded) : nlohmann::json();
}

}  // namespace

PredictionByEviction PredictPathByEviction(const TravelGraph& graph, std::span<const std::uint32_t> path,
                                           const BufferSimulatorOptions& options,
                                           CarriedByEviction* carried) {
  BufferSimulatorOptions min = options, lru = options;
  min.eviction = Eviction::kMin;
  lru.eviction = Eviction::kLru;
  if (!carried) return {PredictPath(graph, path, min), PredictPath(graph, path, lru)};
  CarriedByEviction after;
  PredictionByEviction r{PredictPath(graph, path, min, carried->min, &after.min),
                         PredictPath(graph, path, lru, carried->lru, &after.lru)};
  *carried = std::move(after);
  return r;
}

nlohmann::json PredictedBytesJson(const PredictionByEviction& p) {
  return {{"min", OrNull(p.min)}, {"lru", OrNull(p.lru)}};
}

nlohmann::json PlanRecord(const TravelGraph& graph, const StrategyParams& params,
                          std::span<const Strategy> strategies, std::vector<CarriedByEviction>* carried) {
  if (carried) carried->resize(strategies.size());
  const BufferSimulatorOptions judged = detail::SimulatorOptions(params);
  const std::uint64_t unique = std::max<std::uint64_t>(1, graph.TotalBlockBytes());
  nlohmann::json rows = nlohmann::json::array();
  for (std::size_t k = 0; k < strategies.size(); ++k) {
    const Strategy s = strategies[k];
    const auto start = std::chrono::steady_clock::now();
    Strategy chosen = s;
    AutoDecision decision;
    decision.pick = s;
    const std::vector<std::uint32_t> path = SearchTravelPath(graph, s, params, &chosen, &decision);
    const double search_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const PredictionByEviction predicted =
        PredictPathByEviction(graph, path, judged, carried ? &(*carried)[k] : nullptr);
    auto ratio = [&](const std::optional<SimulationStats>& p) {
      return p ? nlohmann::json(double(p->bytes_loaded) / double(unique)) : nlohmann::json();
    };
    rows.push_back({{"strategy", StrategyName(s)},
                    {"chosen", StrategyName(chosen)},
                    {"search_s", search_s},
                    {"predicted_bytes", PredictedBytesJson(predicted)},
                    {"amplification", {{"min", ratio(predicted.min)}, {"lru", ratio(predicted.lru)}}}});
    // With windows: the same path from an empty device, what the window would load had the
    // previous one not handed its blocks on.
    if (carried)
      rows.back()["predicted_bytes_from_empty"] =
          PredictedBytesJson(PredictPathByEviction(graph, path, judged));
    if (s == Strategy::kAuto && graph.vertex_count() > 0)
      rows.back()["auto"] = {{"rule", decision.rule},
                             {"deterministic", StrategyName(decision.deterministic)},
                             {"deterministic_amplification", decision.amplification},
                             {"ant_steps", decision.ant_steps},
                             {"ant_step_limit", decision.ant_step_limit},
                             {"candidates", decision.candidates_rule},
                             {"local_ran", decision.local_ran},
                             {"local_work", decision.local_work},
                             {"local_work_limit", decision.local_work_limit}};
  }
  return {{"budget_bytes", params.buffer.budget_bytes},
          {"reserve_bytes", params.buffer.reserve_bytes},
          {"unique_bytes", graph.TotalBlockBytes()},
          {"min_budget_bytes", BlockResidency::LargestVertexNeed(graph, params.buffer.reserve_bytes)},
          {"eviction", EvictionName(params.buffer.eviction)},
          {"graph", GraphSummary(graph)},
          {"strategies", rows}};
}

std::vector<Strategy> ParseStrategyList(std::string_view list) {
  if (list == "all")
    return {Strategy::kNaive1, Strategy::kNaive2, Strategy::kMst,    Strategy::kLocal,
            Strategy::kAnt,    Strategy::kSweep,  Strategy::kRandom, Strategy::kAuto};
  std::vector<Strategy> out;
  std::size_t at = 0;
  while (at <= list.size()) {
    const std::size_t comma = std::min(list.find(',', at), list.size());
    const std::string_view name = list.substr(at, comma - at);
    try {
      out.push_back(ParseStrategy(name));
    } catch (const Error&) {
      ThrowBadArguments("--strategies: '" + std::string(name) +
                        "' is not a strategy (naive1, naive2, mst, local, ant, sweep, random, auto, or all)");
    }
    at = comma + 1;
  }
  return out;
}

}  // namespace ooc::shade
