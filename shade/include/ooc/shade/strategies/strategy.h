// SEARCHTRAVELPATH (Algorithm 3 line 3): the paper's "Graph Traversal Strategies", and ours.
//
// Deterministic strategies, Algorithm 4 (strategy_naive.cpp, strategy_mst.cpp):
//   naive1  from a RANDOM start, SHORTESTEDGE among unvisited vertices sharing the current
//           submatrix until none is left, then one step to the nearest unvisited vertex sharing
//           the current mesh block, and again;
//   naive2  the same with mesh block first, then submatrix;
//   mst     the nearest unvisited vertex, whatever it shares (SHORTESTEDGE over the whole
//           unvisited_list).
// Where the paper's naive loop ends at NULL while unvisited vertices remain (the graph has
// several components, or the current vertex has no unvisited neighbour of the asked kind), we
// continue from a new vertex drawn by the paper's RANDOM from unvisited_list, so a path holds
// every vertex exactly once. mst never needs this: its SHORTESTEDGE spans all unvisited
// vertices.
//
// Cost: O(V log V) to build the graph (BuildGraph sorts its lists), then O(V) amortised per
// search (mst: O(V log V), one more sort), with no scan of all unvisited vertices per step: the graph's CSR
// lists are sorted by the weight into each entry, so SHORTESTEDGE over a list is its first unvisited entry,
// found by a per-list cursor that only moves forward; mst's "nearest non-neighbour" is the first unvisited
// vertex of a global order by VertexBytes, again with a forward cursor; RANDOM draws from an array of the
// unvisited vertices with swap-removal.
//
// Non-deterministic strategies, Algorithms 5-6 (they run the buffer simulator,
// buffer_simulator.h, at the real budget, so their edge weights change with the buffer state):
//   local   LOCALSEARCH (strategy_local.cpp): the next vertex is the one of least cost given
//           the simulated buffer. --local-cost distance is the paper's cost (summed DISTANCE to
//           all in-core vertices), with candidates restricted to the unvisited vertices sharing a
//           block with an in-core vertex plus one fallback (the vertex with the fewest bytes) —
//           exact without the state-budget rule below; --local-cost buffer (the default) costs
//           what the buffer must load, the paper's sum breaking ties. No step scans all of
//           unvisited_list (O(V) per step, O(V²) in all, in the paper).
//   ant     ANTCOLONY (strategy_ant.cpp): DIVIDEINTOSUBGRAPH, then per subgraph NUM_ANT ants
//           on threads for MAX_ITERATIONS, RANDOMSELECT by distance and pheromone,
//           UPDATEPHEROMONE from the simulated bytes, the buffer state carried over.
// Ours, not the paper's:
//   sweep   (strategy_sweep.cpp) batches of submatrices whose states and light blocks fit the
//           budget together, each batch visited mesh block by mesh block, so a mesh block is
//           loaded once per batch instead of once per submatrix; for graphs where a submatrix
//           touches more mesh blocks than the budget holds.
// Baseline, not a strategy:
//   random  a seeded random order (strategy_random.cpp), for the benchmark's I/O baseline.
// auto picks one of them by the rule measured in docs/strategies.md (ResolveStrategy).
//
// The strategies that run the simulator (local, ant, random) only pick vertices the simulator
// allows (BufferSimulator::CanSwapIn): a new submatrix opens beside others only while all
// their states and the largest vertex of any of them fit the budget, so the scheduler never
// rejects their path. The deterministic strategies ignore the budget, as the paper's do.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "ooc/shade/core/buffer_simulator.h"
#include "ooc/shade/core/travel_graph.h"

namespace ooc::shade {

enum class Strategy { kNaive1, kNaive2, kMst, kLocal, kAnt, kSweep, kRandom, kAuto };

// The cost LOCALSEARCH minimises (strategy_local.cpp, docs/strategies.md):
//   kBuffer    the bytes the simulated buffer must load (and allocate: a new submatrix's state,
//              its light block and its mesh blocks not in core), ties broken by the paper's sum
//              of distances to the in-core vertices. The default: it measured 3-10x less I/O.
//   kDistance  the paper's Algorithm 5 as written: the sum of DISTANCE to all in-core vertices.
enum class LocalCost { kBuffer, kDistance };

// Parameters of every strategy (the `ooc-shade render` flags in brackets; docs/strategies.md).
struct StrategyParams {
  std::uint64_t seed = 1;  // [--strategy-seed] seeds RANDOM (start vertex, restarts, ants)
  // The device the simulator emulates (local, ant, random, auto): budget_bytes 0 = unlimited.
  BufferSimulatorOptions buffer;
  LocalCost local_cost = LocalCost::kBuffer;  // [--local-cost buffer|distance]
  // Algorithm 6.
  std::uint32_t ants = 8;             // [--ants] NUM_ANT, per iteration
  std::uint32_t ant_iterations = 4;   // [--ant-iterations] MAX_ITERATIONS, per subgraph
  std::uint32_t subgraph_size = 128;  // [--subgraph-size] DIVIDEINTOSUBGRAPH's vertices per subgraph
  double alpha = 2.0;                 // [--alpha] weight of the distance term
  double beta = 1.0;                  // [--beta] weight of the pheromone term
  double theta = 0.0;                 // [--theta] distance scale in bytes; 0 = the mean block bytes
  double gamma = 0.0;                 // [--gamma] bytes added to a distance; 0 = theta / 64
  double evaporation = 0.5;           // [--evaporation] share of the pheromone lost per iteration
  std::uint32_t threads = 0;          // [--ant-threads] 0 = min(ants, hardware threads)
  // [--ant-max-steps] 0 = no cap; else ant stops iterating once its draws (ants x n x n per
  // iteration of a subgraph of n vertices) would pass it, and keeps its best path so far: the
  // subgraphs from there keep their division order. Deterministic (a count, not a clock).
  std::uint64_t ant_max_steps = 0;
  // auto (and ant's starting path) run local only where its predicted work, (block loads +
  // evictions of naive1's path) x the mean mesh block's vertices + the vertices, is at most this
  // (about 60 s on the 2-core VM: docs/strategies.md). No flag; the tests lower it.
  std::uint64_t auto_local_work_limit = 1'500'000'000;
};

// The --strategy names, one row per Strategy, each with a line of help. ParseStrategy,
// StrategyName, the error listing the names, the CLI's choices and help text, and the test that
// schemas/*.json enumerate the same names all read this table.
struct StrategyChoice {
  Strategy value;
  const char* name;
  const char* help;
};
inline constexpr StrategyChoice kStrategyChoices[] = {
    {Strategy::kNaive1, "naive1", "the paper's NAIVEONE: submatrix first, then mesh block"},
    {Strategy::kNaive2, "naive2", "the paper's NAIVETWO: mesh block first"},
    {Strategy::kMst, "mst", "the paper's MST: the nearest unvisited vertex"},
    {Strategy::kLocal, "local", "the paper's LOCALSEARCH"},
    {Strategy::kAnt, "ant", "the paper's ANTCOLONY"},
    {Strategy::kSweep, "sweep", "batches swept mesh block by mesh block"},
    {Strategy::kRandom, "random", "a seeded random order, a baseline"},
    {Strategy::kAuto, "auto", "the rule measured in docs/strategies.md"},
};

// The --local-cost names (LocalCost), each with a line of help, as kStrategyChoices.
struct LocalCostChoice {
  LocalCost value;
  const char* name;
  const char* help;
};
inline constexpr LocalCostChoice kLocalCostChoices[] = {
    {LocalCost::kBuffer, "buffer", "bytes the simulated buffer loads"},
    {LocalCost::kDistance, "distance", "the paper's sum of distances to the in-core vertices"},
};

// Parses --strategy: a name of kStrategyChoices ("auto" is kAuto, which ResolveStrategy turns
// into one of the others). Anything else throws ooc::Error kBadArguments listing the names.
// Safe on any input.
Strategy ParseStrategy(std::string_view name);
// The strategy's name in kStrategyChoices.
const char* StrategyName(Strategy strategy);
// Parses --local-cost: a name of kLocalCostChoices; anything else throws ooc::Error
// kBadArguments listing the names.
LocalCost ParseLocalCost(std::string_view name);
// The cost's name in kLocalCostChoices.
const char* LocalCostName(LocalCost cost);
// What kAuto decided, and why (plan's "auto" field): the best deterministic path's strategy and
// its predicted I/O over the compulsory, ant's predicted search steps (vertices x ants x
// iterations x min(subgraph_size, vertices)) against the limit, the pick and the rule that made it.
// Which deterministic candidates ran is decided by predicted work too: local only where
// its predicted work (local_work: (loads + evictions of naive1's path) x the mean mesh block's
// vertices + the vertices) is at most local_work_limit (StrategyParams::auto_local_work_limit);
// candidates_rule says which way that went.
struct AutoDecision {
  Strategy pick = Strategy::kLocal, deterministic = Strategy::kLocal;
  double amplification = 0;
  std::uint64_t ant_steps = 0, ant_step_limit = 0;
  std::uint64_t local_work = 0, local_work_limit = 0;
  bool local_ran = true;
  const char* rule = "";
  const char* candidates_rule = "";
};

// kAuto -> the strategy the measured rule of docs/strategies.md picks for this graph and
// params.buffer: of naive1, local (where its predicted work is within the limit, AutoDecision)
// and sweep the one whose predicted I/O is lower (the simulator is exact), or ant (which starts from that
// path and never loads more) when that prediction is above 1.5x the compulsory and ant's predicted search
// steps are at most 2*10^7 (about 5 s on the 2-core VM; AutoDecision); any other strategy is returned
// unchanged. Costs a naive1 and a sweep search, a local search where its predicted work is within
// the limit, and up to three simulations for kAuto.
Strategy ResolveStrategy(Strategy strategy, const TravelGraph& graph, const StrategyParams& params);
// Checks the parameters: ants, ant_iterations >= 1, subgraph_size in [2, 4096], alpha, beta >= 0,
// theta, gamma >= 0 and finite, evaporation in [0, 1]. Throws kBadArguments naming the flag.
void ValidateStrategyParams(const StrategyParams& params);

// SEARCHTRAVELPATH: a permutation of 0 .. graph.vertex_count()-1 in visiting order.
// Deterministic for a given graph, strategy and params (whatever params.threads is). When
// `chosen` is given it receives the strategy that ran (ResolveStrategy's answer for kAuto; auto
// searches naive1's and local's paths once and reuses the one it keeps, or hands it to ant).
// Preconditions: `graph` came from BuildGraph; params valid (ValidateStrategyParams). local,
// ant, random and auto throw kResourceLimit when params.buffer cannot hold the largest vertex.
// With kAuto and `decision`, it receives what the rule decided and why.
std::vector<std::uint32_t> SearchTravelPath(const TravelGraph& graph, Strategy strategy,
                                            const StrategyParams& params, Strategy* chosen = nullptr,
                                            AutoDecision* decision = nullptr);

// The strategies themselves (SearchTravelPath dispatches to them). Algorithm 4's NAIVEONE,
// NAIVETWO and MST; Algorithm 5's LOCALSEARCH; Algorithm 6's ANTCOLONY; the random baseline.
std::vector<std::uint32_t> NaiveOne(const TravelGraph& graph, const StrategyParams& params);
std::vector<std::uint32_t> NaiveTwo(const TravelGraph& graph, const StrategyParams& params);
std::vector<std::uint32_t> Mst(const TravelGraph& graph, const StrategyParams& params);
std::vector<std::uint32_t> LocalSearch(const TravelGraph& graph, const StrategyParams& params);
std::vector<std::uint32_t> AntColony(const TravelGraph& graph, const StrategyParams& params);
// Sweep also gives the simulator's prediction for the path it returns (it judged every candidate
// by it) through `predicted_bytes` when that is not null.
std::vector<std::uint32_t> Sweep(const TravelGraph& graph, const StrategyParams& params,
                                 std::uint64_t* predicted_bytes = nullptr);
std::vector<std::uint32_t> RandomOrder(const TravelGraph& graph, const StrategyParams& params);

// DIVIDEINTOSUBGRAPH (Algorithm 6 line 2): groups the submatrices, whole and in the order of
// their first vertex in `order` (a permutation; ant uses local's), into subgraphs of at most
// max_size vertices; a subgraph lists its vertices in their order in `order`, so an order that
// keeps each submatrix consecutive (naive1's) is cut into consecutive pieces. A submatrix with
// more than max_size vertices is cut into subgraphs of its own. So when a subgraph begins no
// submatrix is half done, and an ant can always finish its subgraph within the budget.
// Precondition: max_size >= 1. O(V).
std::vector<std::vector<std::uint32_t>> DivideIntoSubgraph(const TravelGraph& graph,
                                                           std::span<const std::uint32_t> order,
                                                           std::uint32_t max_size);

}  // namespace ooc::shade
