// Seed Algorithm 4, NAIVEONE and NAIVETWO, plus what every strategy shares: --strategy
// parsing, the auto rule, SEARCHTRAVELPATH's dispatch, the generator and the unvisited_list.
#include <cmath>
#include <algorithm>
#include <limits>
#include <numeric>
#include <optional>
#include <string>

#include "ooc/format/error.h"
#include "ooc/shade/strategy.h"

namespace ooc::shade {
namespace detail {

std::uint64_t NextRandom(std::uint64_t& state) {
  std::uint64_t z = (state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

double NextUnit(std::uint64_t& state) { return double(NextRandom(state) >> 11) * 0x1.0p-53; }

BufferSimulatorOptions SimulatorOptions(const StrategyParams& params) {
  BufferSimulatorOptions o = params.buffer;
  if (o.budget_bytes == 0) o.budget_bytes = std::numeric_limits<std::uint64_t>::max();
  return o;
}

BufferSimulatorOptions SearchSimulatorOptions(const StrategyParams& params) {
  BufferSimulatorOptions o = SimulatorOptions(params);
  o.eviction = Eviction::kLru;
  return o;
}

std::vector<std::uint32_t> VerticesByBytes(const TravelGraph& graph) {
  const std::uint32_t n = graph.vertex_count();
  std::vector<std::uint64_t> bytes(n);
  for (std::uint32_t v = 0; v < n; ++v) bytes[v] = graph.VertexBytes(v);
  std::vector<std::uint32_t> order(n);
  std::iota(order.begin(), order.end(), 0u);
  std::sort(order.begin(), order.end(), [&](std::uint32_t a, std::uint32_t b) {
    return bytes[a] != bytes[b] ? bytes[a] < bytes[b] : a < b;
  });
  return order;
}

UnvisitedList::UnvisitedList(const TravelGraph& graph, std::uint64_t seed)
    : graph_(graph),
      live_(graph.vertex_count()),
      position_(graph.vertex_count()),
      submatrix_cursor_(graph.submatrix_offsets.begin(), graph.submatrix_offsets.end() - 1),
      mesh_cursor_(graph.mesh_offsets.begin(), graph.mesh_offsets.end() - 1),
      rng_state_(seed) {
  for (std::uint32_t v = 0; v < graph.vertex_count(); ++v) live_[v] = position_[v] = v;
}

void UnvisitedList::Remove(std::uint32_t v) {
  OOC_CHECK(v < position_.size() && position_[v] != kVisited);
  const std::uint32_t at = position_[v];
  const std::uint32_t last = live_.back();
  live_[at] = last;
  position_[last] = at;
  live_.pop_back();
  position_[v] = kVisited;
}

std::uint32_t UnvisitedList::Random() {
  if (live_.empty()) return kNone;
  // Multiply-shift maps 32 random bits onto [0, n) without a modulo's division.
  const std::uint64_t r = NextRandom(rng_state_) >> 32;
  return live_[std::size_t((r * live_.size()) >> 32)];
}

std::uint32_t UnvisitedList::ShortestEdgeInSubmatrix(std::uint32_t i) {
  std::uint32_t& c = submatrix_cursor_[i];
  const std::uint32_t end = graph_.submatrix_offsets[i + 1];
  // Visited entries never become unvisited again, so the cursor only moves forward.
  while (c < end && visited(graph_.submatrix_vertices[c])) ++c;
  return c < end ? graph_.submatrix_vertices[c] : kNone;
}

std::uint32_t UnvisitedList::ShortestEdgeInMeshBlock(std::uint32_t j) {
  if (j == kNoMeshBlock) return kNone;
  std::uint32_t& c = mesh_cursor_[j];
  const std::uint32_t end = graph_.mesh_offsets[j + 1];
  while (c < end && visited(graph_.mesh_vertices[c])) ++c;
  return c < end ? graph_.mesh_vertices[c] : kNone;
}

PredictedPath BestDeterministicPath(const TravelGraph& graph, const StrategyParams& params) {
  const BufferSimulatorOptions options = SimulatorOptions(params);
  PredictedPath best{LocalSearch(graph, params), Strategy::kLocal, 0};
  const std::optional<SimulationStats> local = PredictPath(graph, best.path, options);
  OOC_CHECK(local.has_value());
  best.bytes = local->bytes_loaded;
  std::vector<std::uint32_t> naive = NaiveOne(graph, params);
  const std::optional<SimulationStats> predicted = PredictPath(graph, naive, options);
  OOC_CHECK(predicted.has_value());
  if (predicted->bytes_loaded < best.bytes) best = {std::move(naive), Strategy::kNaive1, predicted->bytes_loaded};
  // Sweep keeps only a path the simulator accepted, and says what it predicted for it.
  std::uint64_t swept = 0;
  std::vector<std::uint32_t> sweep = Sweep(graph, params, &swept);
  if (swept < best.bytes) best = {std::move(sweep), Strategy::kSweep, swept};
  return best;
}

}  // namespace detail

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
  // The seed's loop ends at NULL; we restart from RANDOM until unvisited_list is empty.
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

Strategy ParseStrategy(std::string_view name) {
  for (Strategy s : {Strategy::kNaive1, Strategy::kNaive2, Strategy::kMst, Strategy::kLocal, Strategy::kAnt,
                     Strategy::kSweep, Strategy::kRandom, Strategy::kAuto}) {
    if (name == StrategyName(s)) return s;
  }
  ThrowBadArguments("--strategy '" + std::string(name) +
                    "': unknown; expected naive1, naive2, mst, local, ant, sweep, random or auto");
}

const char* StrategyName(Strategy strategy) {
  switch (strategy) {
    case Strategy::kNaive1:
      return "naive1";
    case Strategy::kNaive2:
      return "naive2";
    case Strategy::kMst:
      return "mst";
    case Strategy::kLocal:
      return "local";
    case Strategy::kAnt:
      return "ant";
    case Strategy::kSweep:
      return "sweep";
    case Strategy::kRandom:
      return "random";
    case Strategy::kAuto:
      return "auto";
  }
  return "unknown";
}

// The auto rule, measured with bench/strategy_bench.py (docs/strategies.md): the simulator's
// prediction is exact, so of the two fast strategies the one predicted to load less is taken —
// local on most budgets, naive1 where the budget holds little more than one vertex (a submatrix
// at a time is then the best order); where that still loads well above the compulsory, ant cut
// the I/O further at a search cost of about 100 µs per vertex, worth it up to
// kAutoAntMaxVertices vertices.
constexpr double kAutoAntAboveAmplification = 1.5;
constexpr std::uint32_t kAutoAntMaxVertices = 200000;

namespace {

// The auto rule on BestDeterministicPath's result.
Strategy AutoChoice(const TravelGraph& graph, const detail::PredictedPath& best) {
  const double unique = double(std::max<std::uint64_t>(1, graph.TotalBlockBytes()));
  if (graph.vertex_count() <= kAutoAntMaxVertices && double(best.bytes) > kAutoAntAboveAmplification * unique)
    return Strategy::kAnt;
  return best.strategy;
}

}  // namespace

Strategy ResolveStrategy(Strategy strategy, const TravelGraph& graph, const StrategyParams& params) {
  if (strategy != Strategy::kAuto) return strategy;
  if (graph.vertex_count() == 0) return Strategy::kLocal;
  return AutoChoice(graph, detail::BestDeterministicPath(graph, params));
}

void ValidateStrategyParams(const StrategyParams& p) {
  auto bad = [](const char* flag, const std::string& why) { ThrowBadArguments(std::string(flag) + ": " + why); };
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
  if (!std::isfinite(p.evaporation) || p.evaporation < 0 || p.evaporation > 1) bad("--evaporation", "must be in [0, 1]");
}

std::vector<std::uint32_t> SearchTravelPath(const TravelGraph& graph, Strategy strategy,
                                            const StrategyParams& params, Strategy* chosen) {
  if (strategy == Strategy::kAuto && graph.vertex_count() > 0) {
    detail::PredictedPath best = detail::BestDeterministicPath(graph, params);
    const Strategy pick = AutoChoice(graph, best);
    if (chosen) *chosen = pick;
    return pick == Strategy::kAnt ? detail::AntColonyFrom(graph, params, std::move(best.path)) : std::move(best.path);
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
