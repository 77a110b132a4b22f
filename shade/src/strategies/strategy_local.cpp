// LOCALSEARCH, Algorithm 5 of the paper: from a RANDOM start, SWAPIN the current vertex into the
// buffer simulator (buffer_simulator.h: an exact replay of the scheduler at the real budget), then
// move to the unvisited vertex of least cost, until unvisited_list is empty. Two costs
// (StrategyParams::local_cost, --local-cost):
//
// kDistance: the paper's cost, the sum of DISTANCE (edge weight) from every in-core vertex.
//   The paper scans every unvisited vertex at every step (O(V) per step, O(V²) in all). We
//   evaluate only
//     (1) every unvisited vertex of an open submatrix (one with a vertex swapped in and one to
//         come: its state is live, so there are few of them — the budget bounds their states);
//     (1b) every unvisited vertex of the other submatrices that read a light block used by an
//         in-core vertex (the budget bounds those blocks; each has a few submatrices);
//     (2) for each mesh block used by an in-core vertex, its first unvisited vertex (in the mesh
//         list's order, by light block bytes) whose submatrix is not open and whose light block
//         is used by no in-core vertex;
//     (3) the fallback: the unvisited vertex with the fewest VertexBytes (a global sorted order).
//   This restriction loses nothing. With W the in-core vertices, the cost of a candidate c of
//   light block l and mesh block j is |W|·(S_l + M_j) - n_light(l)·S_l - n_mesh(j)·M_j
//   (BufferSimulator::DistanceSum). Every unvisited c with n_light(l) > 0 is in (1) or (1b).
//   One with n_light(l) = 0 and n_mesh(j) > 0 costs S_l·|W| + const(j), least for the least
//   S_l: (2), or in (1) if its submatrix is open. One with n_light = n_mesh = 0 costs
//   VertexBytes(c)·|W| >= VertexBytes(fallback)·|W| >= cost(fallback): (3). So the minimum over
//   (1)-(3) is the minimum over unvisited_list (a test checks it against the full scan). Ties go
//   to fewer bytes loaded now, then to the smaller vertex id.
//   Measured (docs/strategies.md), this cost is poor when many vertices are in core: the
//   |W|·VertexBytes term dominates, so it prefers small vertices wherever their blocks are and
//   jumps between submatrices, reloading their light blocks (3-15x the compulsory I/O where
//   naive1 needs 1-3.6x).
//
// kBuffer (the default): the cost is what the simulated buffer must bring in, with the paper's
//   distance sum only as the tie-break:
//     a vertex of an open submatrix costs its missing block bytes (BufferSimulator::
//     MissingBlockBytes: 0 when its mesh block is in core);
//     opening a new submatrix i costs its light block unless it is in core (another submatrix
//     reading the same block may have brought it) + its state + the bytes of its mesh blocks
//     that are not in core now — the whole submatrix, since its state stays alive until the
//     last of them is done.
//   The cheapest open vertex is taken unless opening a new submatrix costs less; within a
//   submatrix the vertex that loads least goes first (in-core mesh blocks before the others),
//   ties by the distance sum, then by vertex id. The new submatrix is the cheapest "ready" one
//   (all its mesh blocks in core); else, of those whose only missing mesh block is the one that
//   would make the most submatrices ready, the cheapest; else the one with the least to load.
//   Candidates: (1) as above, plus min-trees over the unstarted submatrices (and over the mesh
//   blocks, by how many submatrices each alone keeps from being ready) whose keys follow the
//   simulator's loads and evictions (a mesh block's load or eviction updates the submatrices in
//   its list, a light block's those that read it). Step cost: O(vertices of open submatrices +
//   log S), plus O(list · (log S + the submatrix's vertices)) per mesh block loaded or evicted
//   and O(submatrices of the block · log S) per light block; no O(V) scan.
//
// Both costs pick only vertices BufferSimulator::CanSwapIn allows (room for the states they
// keep alive). Where the best candidate of (2), (3) or the min-tree fails that test we do not
// look for the next best outside (1), whose vertices always pass: the one approximation.
#include <algorithm>
#include <numeric>

#include "ooc/format/error.h"
#include "ooc/shade/core/buffer_simulator.h"
#include "ooc/shade/strategies/strategy.h"
#include "strategy_internal.h"

namespace ooc::shade {
namespace {

// The unvisited entries of CSR lists in order, skipping visited ones in amortised near-O(1):
// next_[k] points at or before the first unvisited index >= k (path halving, as union-find).
class UnvisitedCsr {
 public:
  UnvisitedCsr(const std::vector<std::uint32_t>& items, std::uint32_t vertex_count)
      : items_(items), next_(items.size() + 1), where_(vertex_count, BufferSimulator::kNone) {
    std::iota(next_.begin(), next_.end(), 0u);
    for (std::uint32_t k = 0; k < items.size(); ++k) where_[items[k]] = k;
  }
  // The first unvisited index >= k (items_.size() when none).
  std::uint32_t Find(std::uint32_t k) {
    while (next_[k] != k) {
      next_[k] = next_[next_[k]];
      k = next_[k];
    }
    return k;
  }
  void Visit(std::uint32_t v) {
    if (where_[v] != BufferSimulator::kNone) next_[where_[v]] = where_[v] + 1;
  }
  std::uint32_t operator[](std::uint32_t k) const { return items_[k]; }

 private:
  const std::vector<std::uint32_t>& items_;
  std::vector<std::uint32_t> next_, where_;
};

std::vector<std::uint32_t> LocalSearchDistance(const TravelGraph& graph, const StrategyParams& params) {
  const std::uint32_t n = graph.vertex_count();
  if (n == 0) return {};
  BufferSimulator sim(graph, detail::SearchSimulatorOptions(params));
  constexpr std::uint32_t kNone = BufferSimulator::kNone;

  const std::vector<std::uint32_t> by_bytes = detail::VerticesByBytes(graph);
  std::uint32_t global_cursor = 0;
  UnvisitedCsr sub_lists(graph.submatrix_vertices, n), mesh_lists(graph.mesh_vertices, n);
  auto swap_in = [&](std::uint32_t v) {
    sim.SwapIn(v);
    sub_lists.Visit(v);
    mesh_lists.Visit(v);
  };

  std::uint64_t rng = params.seed;
  std::uint32_t current = std::uint32_t((detail::NextRandom(rng) >> 32) * n >> 32);  // RANDOM
  swap_in(current);
  std::uint32_t best = kNone;
  double best_cost = 0;
  std::uint64_t best_missing = 0;
  auto consider = [&](std::uint32_t c) {
    if (sim.swapped(c) || !sim.CanSwapIn(c)) return;
    const double cost = sim.DistanceSum(c);
    const std::uint64_t missing = sim.MissingBlockBytes(c);
    if (best == kNone || cost < best_cost ||
        (cost == best_cost && (missing < best_missing || (missing == best_missing && c < best)))) {
      best = c;
      best_cost = cost;
      best_missing = missing;
    }
  };
  while (sim.swapped_count() < n) {
    best = kNone;
    for (std::uint32_t i : sim.open_submatrices()) {  // (1)
      const std::uint32_t end = graph.submatrix_offsets[i + 1];
      for (std::uint32_t q = sub_lists.Find(graph.submatrix_offsets[i]); q < end; q = sub_lists.Find(q + 1)) {
        consider(sub_lists[q]);
      }
    }
    for (std::uint32_t l : sim.active_light_blocks()) {  // (1b)
      for (std::uint32_t i : graph.SubmatricesOfLightBlock(l)) {
        if (sim.submatrix_open(i)) continue;  // seen in (1)
        const std::uint32_t end = graph.submatrix_offsets[i + 1];
        for (std::uint32_t q = sub_lists.Find(graph.submatrix_offsets[i]); q < end;
             q = sub_lists.Find(q + 1)) {
          consider(sub_lists[q]);
        }
      }
    }
    for (std::uint32_t j : sim.active_mesh_blocks()) {  // (2)
      const std::uint32_t end = graph.mesh_offsets[j + 1];
      for (std::uint32_t q = mesh_lists.Find(graph.mesh_offsets[j]); q < end; q = mesh_lists.Find(q + 1)) {
        const std::uint32_t c = mesh_lists[q];
        if (sim.submatrix_open(graph.vertices[c].submatrix)) continue;            // seen in (1)
        if (sim.InCoreVerticesOfLightBlock(graph.LightBlockOf(c)) > 0) continue;  // seen in (1b)
        consider(c);
        break;
      }
    }
    while (global_cursor < n && sim.swapped(by_bytes[global_cursor])) ++global_cursor;  // (3)
    if (global_cursor < n) consider(by_bytes[global_cursor]);
    // With no submatrix open every vertex passes CanSwapIn; with one open, its vertices do.
    OOC_CHECK(best != kNone);
    current = best;
    swap_in(current);
  }
  return sim.path();
}

// Min-tree over submatrices: the least key and its submatrix (ties to the lower index).
class MinTree {
 public:
  explicit MinTree(std::uint32_t n) : size_(1) {
    while (size_ < n) size_ *= 2;
    key_.assign(2 * std::size_t(size_), kInfinity);
  }
  void Set(std::uint32_t i, std::uint64_t key) {
    std::size_t k = size_ + i;
    key_[k] = key;
    for (k /= 2; k >= 1; k /= 2) key_[k] = std::min(key_[2 * k], key_[2 * k + 1]);
  }
  std::uint64_t Key(std::uint32_t i) const { return key_[size_ + i]; }
  // The least key, and where it is (kNone when all are kInfinity).
  std::pair<std::uint64_t, std::uint32_t> Min() const {
    if (key_[1] == kInfinity) return {kInfinity, BufferSimulator::kNone};
    std::size_t k = 1;
    while (k < size_) k = key_[2 * k] == key_[k] ? 2 * k : 2 * k + 1;
    return {key_[1], std::uint32_t(k - size_)};
  }
  static constexpr std::uint64_t kInfinity = ~std::uint64_t{0};

 private:
  std::uint32_t size_;
  std::vector<std::uint64_t> key_;
};

std::vector<std::uint32_t> LocalSearchBuffer(const TravelGraph& graph, const StrategyParams& params) {
  const std::uint32_t n = graph.vertex_count();
  if (n == 0) return {};
  BufferSimulator sim(graph, detail::SearchSimulatorOptions(params));
  sim.EnableResidencyEvents(true);
  constexpr std::uint32_t kNone = BufferSimulator::kNone;
  const std::uint32_t submatrices = graph.submatrix_count();

  // Opening cost of every unstarted submatrix: light block + state + mesh blocks not in core.
  std::vector<std::uint64_t> missing_mesh(submatrices, 0);
  for (std::uint32_t v = 0; v < n; ++v) {
    missing_mesh[graph.vertices[v].submatrix] += graph.MeshBytesOrZero(graph.vertices[v].mesh_block);
  }
  MinTree opening(std::max(submatrices, 1u));
  auto light_missing = [&](std::uint32_t i) {
    return sim.in_core(LightBlockId(graph.submatrix_light_block[i])) ? 0 : graph.LightBytesOfSubmatrix(i);
  };
  auto opening_cost = [&](std::uint32_t i) {
    return light_missing(i) + graph.state_bytes[i] + missing_mesh[i];
  };
  for (std::uint32_t i = 0; i < submatrices; ++i) opening.Set(i, opening_cost(i));
  // Unlock bookkeeping: per unstarted submatrix the count of its mesh blocks not in core, the
  // only missing one when the count is 1, and per mesh block how many submatrices it alone keeps
  // from being ready.
  const std::uint32_t meshes = graph.mesh_block_count();
  std::vector<std::uint32_t> missing_count(submatrices, 0), single(submatrices, kNone), unlock(meshes, 0);
  for (std::uint32_t v = 0; v < n; ++v)
    missing_count[graph.vertices[v].submatrix] += graph.vertices[v].mesh_block != kNoMeshBlock;
  MinTree ready(std::max(submatrices, 1u)), unlockers(std::max(meshes, 1u));
  auto ready_key = [&](std::uint32_t i) {
    return missing_count[i] == 0 ? light_missing(i) + graph.state_bytes[i] : MinTree::kInfinity;
  };
  auto unlock_key = [&](std::uint32_t j) {
    if (unlock[j] == 0) return MinTree::kInfinity;
    return (std::uint64_t(0xFFFFFFu - std::min(unlock[j], 0xFFFFFFu)) << 40) |
           std::min<std::uint64_t>(graph.mesh_block_bytes[j], (std::uint64_t{1} << 40) - 1);
  };
  auto set_single = [&](std::uint32_t i, std::uint32_t j) {
    if (single[i] != kNone) {
      --unlock[single[i]];
      unlockers.Set(single[i], unlock_key(single[i]));
    }
    single[i] = j;
    if (j != kNone) {
      ++unlock[j];
      unlockers.Set(j, unlock_key(j));
    }
  };
  auto find_single = [&](std::uint32_t i) {
    for (std::uint32_t x : graph.VerticesOfSubmatrix(i)) {
      const std::uint32_t j = graph.vertices[x].mesh_block;
      if (j != kNoMeshBlock && !sim.in_core(MeshBlockId(j))) return j;
    }
    return kNone;
  };
  for (std::uint32_t i = 0; i < submatrices; ++i) {
    ready.Set(i, ready_key(i));
    if (missing_count[i] == 1) set_single(i, find_single(i));
  }

  UnvisitedCsr sub_lists(graph.submatrix_vertices, n);
  auto swap_in = [&](std::uint32_t v) {
    const std::uint32_t i = graph.vertices[v].submatrix;
    sim.SwapIn(v);
    sub_lists.Visit(v);
    if (opening.Key(i) != MinTree::kInfinity) opening.Set(i, MinTree::kInfinity);
    ready.Set(i, MinTree::kInfinity);
    if (single[i] != kNone) set_single(i, kNone);
    for (const auto& e : sim.residency_events()) {
      if (e.key < graph.light_block_count()) {
        // A light block came or went: the submatrices still to open that read it.
        for (std::uint32_t k : graph.SubmatricesOfLightBlock(e.key)) {
          if (sim.submatrix_started(k)) continue;
          opening.Set(k, opening_cost(k));
          ready.Set(k, ready_key(k));
        }
        continue;
      }
      const std::uint32_t j = e.key - graph.light_block_count();
      for (std::uint32_t x : graph.VerticesOfMeshBlock(j)) {
        const std::uint32_t k = graph.vertices[x].submatrix;
        if (sim.submatrix_started(k)) continue;
        missing_mesh[k] = e.in_core ? missing_mesh[k] - graph.mesh_block_bytes[j]
                                    : missing_mesh[k] + graph.mesh_block_bytes[j];
        opening.Set(k, opening_cost(k));
        missing_count[k] = e.in_core ? missing_count[k] - 1 : missing_count[k] + 1;
        ready.Set(k, ready_key(k));
        set_single(k, missing_count[k] == 1 ? find_single(k) : kNone);
      }
    }
    sim.residency_events().clear();
  };

  // The vertex of submatrix i that loads least now; ties by the paper's distance sum, then id.
  struct Best {
    std::uint32_t vertex = BufferSimulator::kNone;
    std::uint64_t missing = 0;
    double distance = 0;
    void Consider(const BufferSimulator& s, std::uint32_t c) {
      const std::uint64_t m = s.MissingBlockBytes(c);
      const double d = s.DistanceSum(c);
      if (vertex == BufferSimulator::kNone || m < missing ||
          (m == missing && (d < distance || (d == distance && c < vertex)))) {
        vertex = c;
        missing = m;
        distance = d;
      }
    }
  };
  auto best_of = [&](std::uint32_t i, Best& best) {
    const std::uint32_t end = graph.submatrix_offsets[i + 1];
    for (std::uint32_t q = sub_lists.Find(graph.submatrix_offsets[i]); q < end; q = sub_lists.Find(q + 1)) {
      best.Consider(sim, sub_lists[q]);
    }
  };

  std::uint64_t rng = params.seed;
  swap_in(std::uint32_t((detail::NextRandom(rng) >> 32) * n >> 32));  // RANDOM
  while (sim.swapped_count() < n) {
    Best open_best;
    for (std::uint32_t i : sim.open_submatrices()) best_of(i, open_best);  // (1)
    // The new submatrix: the cheapest ready one (all its mesh blocks in core); else one that the
    // mesh block unlocking the most submatrices (their only missing one) makes ready; else the
    // one with the least to load.
    auto [new_cost, new_sub] = opening.Min();
    {
      const auto r = ready.Min();
      if (r.second != kNone) {
        new_cost = r.first;
        new_sub = r.second;
      } else if (const auto u = unlockers.Min(); u.second != kNone) {
        const std::uint32_t j = u.second;
        new_sub = kNone;
        new_cost = MinTree::kInfinity;
        for (std::uint32_t x : graph.VerticesOfMeshBlock(j)) {
          const std::uint32_t k = graph.vertices[x].submatrix;
          if (sim.submatrix_started(k) || single[k] != j) continue;
          const std::uint64_t c = light_missing(k) + graph.state_bytes[k] + graph.mesh_block_bytes[j];
          if (c < new_cost || (c == new_cost && k < new_sub)) {
            new_cost = c;
            new_sub = k;
          }
        }
      }
    }
    bool open_new = new_sub != kNone && (open_best.vertex == kNone || new_cost < open_best.missing);
    Best new_best;
    if (open_new) {
      best_of(new_sub, new_best);
      // Opening beside the open submatrices must leave room for all their states.
      if (open_best.vertex != kNone && !sim.CanSwapIn(new_best.vertex)) open_new = false;
    }
    // With none open every vertex passes CanSwapIn; with one open, its vertices do.
    const std::uint32_t next = open_new ? new_best.vertex : open_best.vertex;
    OOC_CHECK(next != kNone && sim.CanSwapIn(next));
    swap_in(next);
  }
  return sim.path();
}

}  // namespace

std::vector<std::uint32_t> LocalSearch(const TravelGraph& graph, const StrategyParams& params) {
  return params.local_cost == LocalCost::kDistance ? LocalSearchDistance(graph, params)
                                                   : LocalSearchBuffer(graph, params);
}

}  // namespace ooc::shade
