// Internals the strategies share (strategies/*.cpp and their tests only): the generator, the
// simulator options a search judges paths by, unvisited_list of Algorithm 4, and the
// deterministic starting path of ant and auto.
#pragma once

#include <cstdint>
#include <vector>

#include "ooc/shade/core/buffer_simulator.h"
#include "ooc/shade/core/travel_graph.h"
#include "ooc/shade/strategies/strategy.h"

namespace ooc::shade {
namespace detail {

// splitmix64 step: the fixed generator every strategy draws from, so a seed gives the same path
// with every standard library.
std::uint64_t NextRandom(std::uint64_t& state);
// A uniform double in [0, 1) from NextRandom.
double NextUnit(std::uint64_t& state);
// params.buffer with budget 0 read as unlimited: what PredictPath judges a finished path with.
BufferSimulatorOptions SimulatorOptions(const StrategyParams& params);
// The same with LRU eviction, for the simulators that grow a path vertex by vertex (local, ant,
// random): MIN needs the whole future (eviction.h), which they do not have yet.
BufferSimulatorOptions SearchSimulatorOptions(const StrategyParams& params);
// Every vertex sorted by (VertexBytes, id): the fallback candidate order of mst and local.
std::vector<std::uint32_t> VerticesByBytes(const TravelGraph& graph);
// Of naive1's, local's and sweep's paths, the one the simulator predicts to load less (local,
// then naive1, on a tie), with its prediction: the starting point of ant and of auto. All three
// keep their paths within the budget check, so the prediction always exists. naive1 is searched
// and simulated first; its loads give local's predicted work (LocalWork), and where that is above
// params.auto_local_work_limit local does not run (local_ran false).
// local runs only where its predicted work (LocalWork, strategy.cpp) is within
// params.auto_local_work_limit; naive1 and sweep always run.
struct PredictedPath {
  std::vector<std::uint32_t> path;
  Strategy strategy = Strategy::kLocal;
  std::uint64_t bytes = 0;
  std::uint64_t local_work = 0;  // LocalWork's prediction
  bool local_ran = true;
};
PredictedPath BestDeterministicPath(const TravelGraph& graph, const StrategyParams& params);
// LOCALSEARCH's predicted work (strategy_local.cpp's min-tree updates): every block load or
// eviction updates the unstarted submatrices of the block's list, so (loads + evictions) of
// naive1's path (`naive`, simulated: a proxy for local's own) x the mean mesh block's list
// (vertices with a mesh block / mesh blocks) + the vertices once.
std::uint64_t LocalWork(const TravelGraph& graph, const SimulationStats& naive);
// ANTCOLONY with `order` (a permutation of the vertices honouring CanSwapIn, e.g.
// BestDeterministicPath's) as the division order; AntColony passes BestDeterministicPath's.
// SWEEP's submatrix batches (strategy_sweep.cpp) for one batch model: batches of at most `room`
// bytes of states and light blocks (a light block counted at `light_weight` of its bytes), with
// `free_bytes` the budget less the reserve. Exposed for its test against the earlier version.
std::vector<std::uint32_t> SweepWithRoom(const TravelGraph& graph, std::uint64_t free_bytes,
                                         std::uint64_t room, double light_weight);
std::vector<std::uint32_t> AntColonyFrom(const TravelGraph& graph, const StrategyParams& params,
                                         std::vector<std::uint32_t> order);

// unvisited_list of Algorithm 4 with the two searches the strategies need, both amortised O(1):
// RANDOM (a uniform draw from a seeded generator) and SHORTESTEDGE over a submatrix's or a
// mesh block's vertices (the first unvisited entry of its sorted CSR list).
class UnvisitedList {
 public:
  UnvisitedList(const TravelGraph& graph, std::uint64_t seed);
  bool empty() const { return live_.empty(); }
  bool visited(std::uint32_t v) const { return position_[v] == kVisited; }
  // Removes v. Precondition: v is unvisited (OOC_CHECK).
  void Remove(std::uint32_t v);
  // RANDOM: an unvisited vertex, or kNone when empty.
  std::uint32_t Random();
  // SHORTESTEDGE(u, all unvisited vertices sharing submatrix i / mesh block j): the nearest,
  // or kNone. kNoMeshBlock has no list and returns kNone.
  std::uint32_t ShortestEdgeInSubmatrix(std::uint32_t i);
  std::uint32_t ShortestEdgeInMeshBlock(std::uint32_t j);
  static constexpr std::uint32_t kNone = 0xFFFFFFFFu;

 private:
  static constexpr std::uint32_t kVisited = 0xFFFFFFFFu;
  const TravelGraph& graph_;
  std::vector<std::uint32_t> live_;                            // unvisited vertices, any order
  std::vector<std::uint32_t> position_;                        // v -> index in live_, or kVisited
  std::vector<std::uint32_t> submatrix_cursor_, mesh_cursor_;  // forward cursors into the CSR
  std::uint64_t rng_state_;
};

}  // namespace detail
}  // namespace ooc::shade
