// SWEEP: batches of submatrices, each batch's vertices visited mesh block by mesh block. Not a
// strategy of the paper: ours, for graphs whose submatrices each touch more mesh blocks than the
// budget holds (docs/strategies.md, bunny-box), where every strategy of Algorithms 4-6 keeps
// few submatrices open and reloads most of a submatrix's mesh blocks for the next one.
//
// A batch is a set of submatrices whose states and light blocks fit the budget together, less
// room for two mesh blocks (the one visited and the next) or one (Sweep tries both and keeps
// the path the buffer simulator predicts to load less). Its vertices are then visited in
// mesh-block order, so each mesh block of the batch's union is loaded once for all of its
// submatrices, and the light blocks stay in core across the batch. The batch is
// grown greedily: each step adds the submatrix whose mesh blocks add the fewest bytes not yet in
// the batch's union or left in core by the previous batch (ties: more vertices, then lower
// index), until nothing more fits. The mesh blocks left in core are swept first; the rest in
// increasing order of how many vertices of later batches still need them, so the ones in most
// demand are the ones left in core at the end.
//
// Every batch's states close within the batch (a submatrix's vertices are all in it), and with
// the two always-fitting batch models the batch's states + light blocks + one mesh block fit the
// budget, so the scheduler's up-front path check passes; a submatrix that alone exceeds the
// batch room gets a batch of its own, which the least budget (reserve + largest vertex with its
// state) always holds. Sweep also tries batch models that overcommit the light blocks (in
// Sweep) and keeps whichever path the simulator predicts to load least.
//
// Cost: an indexed binary heap of the submatrices not batched yet (CandidateHeap: one entry per
// submatrix, its key changed in place), and per mesh block the list of those submatrices (a
// batched one leaves every list it is in: O(its vertices)). A block joining the batch's union
// lowers the keys of the submatrices in its list, O(log S) each; at a batch's end nothing is
// uncovered block by block: the keys are reset from each submatrix's total bytes less the blocks
// kept in core, and the heap rebuilt, O(S + those blocks' lists). So a batch costs
// O(S + its union's live lists x log S), and memory is O(V + S) words whatever the batch count:
// the lists (4 words per vertex), the path, the heap (3 words per submatrix). A batch stops after
// kMaxMisfits consecutive distinct candidates that do not fit (the room is nearly full).
// The heap used to be a std::priority_queue with an entry per fall: on the full museum (9.8 M
// vertices, 87,652 submatrices at 1/64 of the blocks) it passed 8.8 GiB and 497 s of CPU without
// finishing one plan; now the plan takes 177 s of CPU at 1.05 GiB peak (docs/bench-render.md).
// The paths are those of the earlier greedy (StrategySweep.SamePathsAsTheEarlierGreedy). Sweep
// builds 17 such paths (its batch models) and simulates each.
//
// Sweep also tries the transposed batches (MeshBatchSweep): a batch of mesh blocks held in core
// while the light blocks stream past them, for graphs whose light blocks are the larger part of
// the bytes and whose states are small enough to stay alive across batches (recomputed cuts).
// Its batch grows greedily by the mesh block that reads the fewest light-block bytes not yet
// read by the batch (counting those of the previous batch as read: they may still be in core),
// until the mesh bytes pass the room; the batch's vertices go light block by light block (so
// each light block is loaded once per batch), in increasing light-block order in one batch and
// decreasing in the next (so the last light blocks of a batch are the first of the next, where
// MIN still has them). Cost: a lazy min-heap of mesh blocks by added bytes, O(log) per (light
// block, mesh block) pair a mark changes, a batch stopping after kMaxMisfits blocks in a row
// that do not fit, and a sort of the V vertices; 5 room shares, each simulated. Predicted at 1/8
// with recomputed cuts: bunny-box 1.88x -> 1.76x, the 30-bunny scene of
// bench/strategy_plan_bench.py 4.83x -> 2.33x (docs/strategies.md).
#include <algorithm>
#include <cstdint>
#include <functional>
#include <numeric>
#include <optional>
#include <queue>
#include <tuple>
#include <utility>
#include <vector>

#include "ooc/format/error.h"
#include "ooc/shade/strategies/strategy.h"
#include "strategy_internal.h"

namespace ooc::shade {
namespace {

constexpr std::uint32_t kMaxMisfits = 64;
// The overcommitted batch models Sweep tries (below): shares of the free memory a batch may
// claim, and the part of a light block's bytes it counts.
constexpr double kRoomShares[] = {0.6, 0.7, 0.8, 0.9, 1.0};
constexpr double kLightWeights[] = {1.0, 0.5, 0.25};
// MeshBatchSweep's rooms: these shares of the free memory, less every state and the largest
// light block (shares above 1 overcommit: MIN then evicts some of the batch's mesh blocks).
constexpr double kMeshBatchShares[] = {0.9, 1.0, 1.1, 1.2, 1.3};

// The not yet batched submatrices by the batch model's order: the fewest mesh bytes added to the
// batch first, then the most vertices, then the lowest index (a total order, so the pick does
// not depend on the order of the updates). A binary heap with each submatrix's position, so a
// key changes in place: one entry per submatrix, never a copy (memory O(S)).
class CandidateHeap {
 public:
  CandidateHeap(const std::vector<std::uint64_t>& added, const TravelGraph& graph)
      : added_(added), graph_(graph), position_(graph.submatrix_count(), kOut) {}
  bool empty() const { return heap_.empty(); }
  bool contains(std::uint32_t i) const { return position_[i] != kOut; }
  std::uint32_t top() const { return heap_.front(); }
  // Rebuilds the heap over `members` (Floyd's heapify, O(n)).
  void Assign(const std::vector<std::uint32_t>& members) {
    for (std::uint32_t i : heap_) position_[i] = kOut;
    heap_ = members;
    for (std::uint32_t k = 0; k < heap_.size(); ++k) position_[heap_[k]] = k;
    for (std::size_t k = heap_.size() / 2; k-- > 0;) Down(std::uint32_t(k));
  }
  void Remove(std::uint32_t i) {
    const std::uint32_t k = position_[i];
    const std::uint32_t last = heap_.back();
    heap_.pop_back();
    position_[i] = kOut;
    if (last == i) return;
    heap_[k] = last;
    position_[last] = k;
    Up(k);
    Down(position_[last]);
  }
  // added[i] fell: i may move towards the top.
  void Decreased(std::uint32_t i) { Up(position_[i]); }

 private:
  static constexpr std::uint32_t kOut = 0xFFFFFFFFu;
  bool Before(std::uint32_t a, std::uint32_t b) const {
    if (added_[a] != added_[b]) return added_[a] < added_[b];
    const std::size_t va = graph_.VerticesOfSubmatrix(a).size(), vb = graph_.VerticesOfSubmatrix(b).size();
    if (va != vb) return va > vb;
    return a < b;
  }
  void Place(std::uint32_t k, std::uint32_t i) {
    heap_[k] = i;
    position_[i] = k;
  }
  void Up(std::uint32_t k) {
    const std::uint32_t i = heap_[k];
    while (k > 0) {
      const std::uint32_t parent = (k - 1) / 2;
      if (!Before(i, heap_[parent])) break;
      Place(k, heap_[parent]);
      k = parent;
    }
    Place(k, i);
  }
  void Down(std::uint32_t k) {
    const std::uint32_t i = heap_[k], n = std::uint32_t(heap_.size());
    for (;;) {
      std::uint32_t child = 2 * k + 1;
      if (child >= n) break;
      if (child + 1 < n && Before(heap_[child + 1], heap_[child])) ++child;
      if (!Before(heap_[child], i)) break;
      Place(k, heap_[child]);
      k = child;
    }
    Place(k, i);
  }
  const std::vector<std::uint64_t>& added_;
  const TravelGraph& graph_;
  std::vector<std::uint32_t> heap_, position_;
};

}  // namespace

namespace detail {

std::vector<std::uint32_t> SweepWithRoom(const TravelGraph& graph, std::uint64_t free_bytes,
                                         std::uint64_t room, double light_weight) {
  const std::uint32_t S = graph.submatrix_count(), M = graph.mesh_block_count(),
                      L = graph.light_block_count(), V = graph.vertex_count();
  constexpr std::uint32_t kNone = 0xFFFFFFFFu;
  std::vector<std::uint32_t> path;
  path.reserve(V);

  // Per mesh block, the submatrices not batched yet that read it (each once: a vertex is one
  // (submatrix, mesh block) pair), in a segment of `live_sub` starting at mesh_offsets[j] whose
  // first live_count[j] entries are live; live_at[v] is vertex v's entry (swap-removal keeps it).
  // Covering a block then touches only the submatrices it can still change.
  std::vector<std::uint32_t> live_sub(graph.mesh_vertices.size()), live_vertex(graph.mesh_vertices.size()),
      live_at(V, kNone), live_count(M);
  for (std::uint32_t j = 0; j < M; ++j) {
    live_count[j] = graph.mesh_offsets[j + 1] - graph.mesh_offsets[j];
    for (std::uint32_t e = graph.mesh_offsets[j]; e < graph.mesh_offsets[j + 1]; ++e) {
      const std::uint32_t v = graph.mesh_vertices[e];
      live_sub[e] = graph.vertices[v].submatrix;
      live_vertex[e] = v;
      live_at[v] = e;
    }
  }
  auto unlist = [&](std::uint32_t v, std::uint32_t j) {  // v's submatrix is batched
    const std::uint32_t e = live_at[v], last = graph.mesh_offsets[j] + --live_count[j];
    live_sub[e] = live_sub[last];
    live_vertex[e] = live_vertex[last];
    live_at[live_vertex[e]] = e;
    live_sub[last] = kNone;
  };

  std::vector<std::uint8_t> covered(M, 0), resident(M, 0), light_in(L, 0);
  std::vector<std::uint64_t> total(S, 0), added(S, 0);
  std::vector<std::uint32_t> demand(M, 0);  // vertices of submatrices not yet batched, per mesh block
  for (std::uint32_t j = 0; j < M; ++j) demand[j] = std::uint32_t(graph.VerticesOfMeshBlock(j).size());
  for (std::uint32_t i = 0; i < S; ++i)
    for (std::uint32_t v : graph.VerticesOfSubmatrix(i))
      total[i] += graph.MeshBytesOrZero(graph.vertices[v].mesh_block);
  std::vector<std::uint32_t> rank(M, 0);        // a mesh block's place in the batch's sweep
  std::vector<std::uint32_t> mesh_index(V, 0);  // v's place in its mesh block's list
  for (std::uint32_t e = 0; e < graph.mesh_vertices.size(); ++e) mesh_index[graph.mesh_vertices[e]] = e;

  CandidateHeap heap(added, graph);
  // Mesh block j joins what the batch has in core: the live submatrices reading it add fewer bytes.
  auto cover = [&](std::uint32_t j) {
    if (covered[j]) return;
    covered[j] = 1;
    const std::uint64_t bytes = graph.mesh_block_bytes[j];
    const std::uint32_t begin = graph.mesh_offsets[j];
    for (std::uint32_t e = begin; e < begin + live_count[j]; ++e) {
      const std::uint32_t i = live_sub[e];
      added[i] -= bytes;
      if (heap.contains(i)) heap.Decreased(i);
    }
  };

  std::vector<std::uint32_t> live(S);  // the submatrices not batched yet, any order
  std::iota(live.begin(), live.end(), 0u);
  std::vector<std::uint8_t> done(S, 0);
  std::vector<std::uint32_t> batch, lights, order, fresh, swept;
  std::vector<std::uint32_t>
      kept_list;  // the mesh blocks `resident` marks (and `covered` at a batch's start)
  std::uint32_t left = S;
  while (left > 0) {
    // The batch starts with what the previous one left in core covered.
    std::size_t w = 0;
    for (std::uint32_t i : live)
      if (!done[i]) live[w++] = i;
    live.resize(w);
    for (std::uint32_t i : live) added[i] = total[i];
    for (std::uint32_t j : kept_list) {
      covered[j] = 1;
      const std::uint32_t begin = graph.mesh_offsets[j];
      for (std::uint32_t e = begin; e < begin + live_count[j]; ++e)
        added[live_sub[e]] -= graph.mesh_block_bytes[j];
    }
    heap.Assign(live);

    // Grow the batch: the first submatrix in the heap's order, while it fits; one that does not
    // fit leaves the heap for this batch; kMaxMisfits of them in a row end the batch.
    batch.clear();
    lights.clear();
    std::uint64_t used = 0;
    std::uint32_t misfit_run = 0;
    while (!heap.empty() && misfit_run < kMaxMisfits) {
      const std::uint32_t i = heap.top();
      heap.Remove(i);
      const std::uint32_t l = graph.submatrix_light_block[i];
      const std::uint64_t need =
          graph.state_bytes[i] +
          (light_in[l] ? 0 : std::uint64_t(light_weight * double(graph.light_block_bytes[l])));
      if (!batch.empty() && used + need > room) {
        ++misfit_run;
        continue;
      }
      misfit_run = 0;
      used += need;
      if (!light_in[l]) {
        light_in[l] = 1;
        lights.push_back(l);
      }
      done[i] = 1;
      --left;
      batch.push_back(i);
      for (std::uint32_t v : graph.VerticesOfSubmatrix(i)) {
        const std::uint32_t j = graph.vertices[v].mesh_block;
        if (j == kNoMeshBlock) continue;
        --demand[j];
        unlist(v, j);
      }
      for (std::uint32_t v : graph.VerticesOfSubmatrix(i))
        if (graph.vertices[v].mesh_block != kNoMeshBlock) cover(graph.vertices[v].mesh_block);
    }
    OOC_CHECK(!batch.empty());
    for (std::uint32_t l : lights) light_in[l] = 0;

    // The batch's mesh blocks: those left in core first, then by the demand of later batches;
    // each block's vertices in the order of its list.
    order.clear();
    fresh.clear();
    swept.clear();
    for (std::uint32_t i : batch)
      for (std::uint32_t v : graph.VerticesOfSubmatrix(i)) {
        const std::uint32_t j = graph.vertices[v].mesh_block;
        if (j == kNoMeshBlock) {
          path.push_back(v);  // needs only its light block
          continue;
        }
        swept.push_back(v);
        if (covered[j] != 2) {
          (resident[j] ? order : fresh).push_back(j);
          covered[j] = 2;  // listed
        }
      }
    std::sort(fresh.begin(), fresh.end(), [&](std::uint32_t a, std::uint32_t b) {
      return demand[a] != demand[b] ? demand[a] < demand[b] : a < b;
    });
    order.insert(order.end(), fresh.begin(), fresh.end());
    for (std::uint32_t k = 0; k < order.size(); ++k) rank[order[k]] = k;
    std::sort(swept.begin(), swept.end(), [&](std::uint32_t a, std::uint32_t b) {
      const std::uint32_t ra = rank[graph.vertices[a].mesh_block], rb = rank[graph.vertices[b].mesh_block];
      return ra != rb ? ra < rb : mesh_index[a] < mesh_index[b];
    });
    path.insert(path.end(), swept.begin(), swept.end());

    // What stays in core for the next batch: the last blocks swept, as many as fit beside the
    // next batch's states (estimated by this batch's). Everything else is uncovered.
    for (std::uint32_t j : kept_list) {
      resident[j] = 0;
      covered[j] = 0;
    }
    for (std::uint32_t j : order) covered[j] = 0;
    kept_list.clear();
    std::uint64_t kept = 0;
    for (std::size_t k = order.size(); k-- > 0;) {
      kept += graph.mesh_block_bytes[order[k]];
      if (kept + used > free_bytes) break;
      resident[order[k]] = 1;
      kept_list.push_back(order[k]);
    }
  }
  OOC_CHECK(path.size() == V);
  return path;
}

}  // namespace detail

namespace {

// Which light blocks each mesh block's vertices read (distinct), and the transpose: what
// MeshBatchSweep's greedy works on, the same for every room it is tried with.
struct LightMeshIncidence {
  std::vector<std::vector<std::uint32_t>> lights_of, meshes_of;  // per mesh block, per light block
  explicit LightMeshIncidence(const TravelGraph& graph)
      : lights_of(graph.mesh_block_count()), meshes_of(graph.light_block_count()) {
    std::vector<std::uint32_t> stamp(graph.light_block_count(),
                                     0xFFFFFFFFu);  // the last mesh block that listed it
    for (std::uint32_t j = 0; j < graph.mesh_block_count(); ++j)
      for (std::uint32_t v : graph.VerticesOfMeshBlock(j)) {
        const std::uint32_t l = graph.submatrix_light_block[graph.vertices[v].submatrix];
        if (stamp[l] == j) continue;
        stamp[l] = j;
        lights_of[j].push_back(l);
        meshes_of[l].push_back(j);
      }
  }
};

// The transposed sweep (file comment): batches of mesh blocks of at most `room` bytes (a block
// larger than that gets a batch of its own), visited light block by light block.
std::vector<std::uint32_t> MeshBatchSweep(const TravelGraph& graph, const LightMeshIncidence& incidence,
                                          std::uint64_t room) {
  const std::uint32_t M = graph.mesh_block_count(), L = graph.light_block_count();
  constexpr std::uint32_t kNone = 0xFFFFFFFFu;
  const auto& lights_of = incidence.lights_of;
  const auto& meshes_of = incidence.meshes_of;
  // added[j]: bytes of j's light blocks not read by the batch yet. `heap` holds (added, j) for
  // every mesh block left, the smallest first (then the lower index); an entry whose `added` is
  // no longer current is stale, a fresh one having been pushed when it changed.
  std::vector<std::uint64_t> added(M, 0);
  for (std::uint32_t j = 0; j < M; ++j)
    for (std::uint32_t l : lights_of[j]) added[j] += graph.light_block_bytes[l];
  using Entry = std::pair<std::uint64_t, std::uint32_t>;
  std::priority_queue<Entry, std::vector<Entry>, std::greater<Entry>> heap;
  std::vector<std::uint8_t> read(L, 0), assigned(M, 0);
  for (std::uint32_t j = 0; j < M; ++j) heap.push({added[j], j});
  auto set_read = [&](std::uint32_t l, bool on) {
    if (read[l] == on) return;
    read[l] = on;
    for (std::uint32_t j : meshes_of[l]) {
      added[j] = on ? added[j] - graph.light_block_bytes[l] : added[j] + graph.light_block_bytes[l];
      if (!assigned[j]) heap.push({added[j], j});
    }
  };

  std::vector<std::uint32_t> batch_of(M, 0), listed(L, kNone), misfits;  // listed: the last batch that did
  std::vector<std::uint32_t> read_list, batch_lights;  // marked light blocks; the batch's own
  std::uint32_t left = M;
  for (std::uint32_t batch = 0; left > 0; ++batch) {
    // The previous batch's light blocks count as read; the rest of the earlier marks go.
    for (std::uint32_t l : read_list) set_read(l, false);
    read_list = std::move(batch_lights);
    batch_lights.clear();
    for (std::uint32_t l : read_list) set_read(l, true);
    std::uint64_t used = 0;
    std::uint32_t misfit_run = 0;
    misfits.clear();
    while (!heap.empty() && misfit_run < kMaxMisfits) {
      const auto [bytes, j] = heap.top();
      heap.pop();
      if (assigned[j] || bytes != added[j]) continue;  // stale
      if (used > 0 && used + graph.mesh_block_bytes[j] > room) {
        misfits.push_back(j);
        ++misfit_run;
        continue;
      }
      misfit_run = 0;
      assigned[j] = 1;
      --left;
      batch_of[j] = batch;
      used += graph.mesh_block_bytes[j];
      for (std::uint32_t l : lights_of[j]) {
        if (!read[l]) {
          set_read(l, true);
          read_list.push_back(l);
        }
        if (listed[l] != batch) {  // once per batch
          listed[l] = batch;
          batch_lights.push_back(l);
        }
      }
    }
    for (std::uint32_t j : misfits) heap.push({added[j], j});
  }
  // Batch by batch; inside one, light block by light block (the direction alternating), then
  // submatrix, then mesh block. Vertices without a mesh block go with the first batch.
  std::vector<std::uint32_t> path(graph.vertex_count());
  for (std::uint32_t v = 0; v < graph.vertex_count(); ++v) path[v] = v;
  auto key = [&](std::uint32_t v) {
    const TravelVertex& t = graph.vertices[v];
    const std::uint32_t b = t.mesh_block == kNoMeshBlock ? 0 : batch_of[t.mesh_block];
    const std::uint32_t l = graph.submatrix_light_block[t.submatrix];
    return std::make_tuple(b, b % 2 ? L - 1 - l : l, t.submatrix, t.mesh_block);
  };
  std::sort(path.begin(), path.end(), [&](std::uint32_t a, std::uint32_t b) { return key(a) < key(b); });
  return path;
}

}  // namespace

std::vector<std::uint32_t> Sweep(const TravelGraph& graph, const StrategyParams& params,
                                 std::uint64_t* predicted_bytes) {
  if (predicted_bytes) *predicted_bytes = 0;
  if (graph.vertex_count() == 0) return {};
  const BufferSimulatorOptions options = detail::SimulatorOptions(params);
  std::uint64_t max_mesh = 0;
  for (std::uint64_t b : graph.mesh_block_bytes) max_mesh = std::max(max_mesh, b);
  const std::uint64_t free_bytes = options.budget_bytes - options.reserve_bytes;
  // The batch model has two knobs, and the simulator (exact) picks them per graph: the path
  // predicted to load less, the first on a tie. It also checks that the budget holds the
  // largest vertex (kResourceLimit).
  // - Always fitting: room beside two mesh blocks, the one being visited and the next, so that
  //   loading the next evicts the previous mesh block and not the batch's light blocks; or
  //   beside one, for batches twice as large where light blocks get reloaded instead.
  // - Overcommitted: room for a share of the free memory with light blocks counted at a part of
  //   their bytes. A batch's light blocks then do not all fit beside its mesh blocks, and the
  //   buffer reloads some of them; under --eviction min it keeps the ones needed soonest, which
  //   can cost less than twice the batches (bunny-box at 1/8: 3.56x -> 3.0x with stored cuts,
  //   2.95x -> 2.2x with recomputed ones). A candidate whose states do not fit is skipped.
  struct Knobs {
    std::uint64_t room;
    double light_weight;
  };
  std::vector<Knobs> knobs;
  for (std::uint64_t kept : {2 * max_mesh, max_mesh})
    knobs.push_back({free_bytes > kept ? free_bytes - kept : 0, 1.0});
  for (double share : kRoomShares)
    for (double weight : kLightWeights) knobs.push_back({std::uint64_t(share * double(free_bytes)), weight});
  std::vector<std::uint32_t> best;
  std::uint64_t best_bytes = 0;
  for (std::size_t k = 0; k < knobs.size(); ++k) {
    std::vector<std::uint32_t> path =
        detail::SweepWithRoom(graph, free_bytes, knobs[k].room, knobs[k].light_weight);
    const std::optional<SimulationStats> predicted = PredictPath(graph, path, options);
    // The first two fit by construction (file comment); the overcommitted ones may not.
    OOC_CHECK(k >= 2 || predicted.has_value());
    if (predicted && (best.empty() || predicted->bytes_loaded < best_bytes)) {
      best = std::move(path);
      best_bytes = predicted->bytes_loaded;
    }
  }
  // The transposed batches (file comment), where every state and the largest light block leave
  // room for mesh blocks; a path the states do not fit is skipped.
  std::uint64_t states = 0, max_light = 0;
  for (std::uint64_t b : graph.state_bytes) states += b;
  for (std::uint64_t b : graph.light_block_bytes) max_light = std::max(max_light, b);
  std::optional<LightMeshIncidence> incidence;  // built for the first room that is tried
  for (double share : kMeshBatchShares) {
    const double room = share * double(free_bytes) - double(states) - double(max_light);
    if (room < double(max_mesh)) continue;
    if (!incidence) incidence.emplace(graph);
    std::vector<std::uint32_t> path = MeshBatchSweep(graph, *incidence, std::uint64_t(room));
    const std::optional<SimulationStats> predicted = PredictPath(graph, path, options);
    if (predicted && predicted->bytes_loaded < best_bytes) {
      best = std::move(path);
      best_bytes = predicted->bytes_loaded;
    }
  }
  if (predicted_bytes) *predicted_bytes = best_bytes;
  return best;
}

}  // namespace ooc::shade
