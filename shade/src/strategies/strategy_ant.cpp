// ANTCOLONY, Algorithm 6 of the paper.
//
//   subgraph_list <- DIVIDEINTOSUBGRAPH()        groups of whole submatrices in the order of
//                                                 the best deterministic path (DivideIntoSubgraph)
//   for each subgraph:
//     for MAX_ITERATIONS: NUM_ANT ants in parallel (std::thread), each from
//       buffer.INITIALIZE(intact_path_list)      the simulator state after the path so far
//       (a BufferSimulator checkpoint per thread, rolled back after each ant)
//       RANDOM start, then SWAPIN and RANDOMSELECT until the subgraph is traversed;
//     UPDATEPHEROMONE after each iteration        evaporation, then every ant's deposit
//     path_list_min: the cheapest, COST = bytes the simulator loaded for the subgraph
//   intact_path_list.APPEND(path_list_min)
//
// RANDOMSELECT draws an unvisited vertex c of the subgraph with probability proportional to
//   p_c = sum over in-core vertices w of (θ / (DISTANCE(w, c) + γ))^α + PHEROMONE(w, c)^β.
// The graph's edges are those of the paper's "Neighbor Searching in Graph", between vertices that
// share a block (their DISTANCE, the bytes to load, is smaller than to any other vertex); a pair
// that shares nothing is no edge and adds nothing. So with a = in-core vertices sharing c's
// submatrix and b those sharing its mesh block, the distance part is a·f(M_c) + b·f(S_c), O(1) from
// the simulator's counts; a candidate next to no in-core vertex weighs as one edge of length
// VertexBytes(c), so a step can always leave the in-core region. (Summing f over non-edges as well
// would drown the few in-core neighbours in hundreds of unrelated vertices: the draw would be near
// uniform.) Only candidates the simulator allows (CanSwapIn) are drawn.
//
// Pheromone lives on the edges inside the current subgraph (a dense n×n matrix, n <=
// subgraph_size), starting at 0. After each iteration it evaporates by the factor
// (1 - evaporation), then every ant adds Δ = (C_ref + θ) / (C_ant + θ) to each edge from an
// in-core vertex of the subgraph to the vertex it swapped in, at every step (the paper: "add
// pheromone to edges from active vertices to the one swapped-in at each step"), where C_ref is
// the cost of the subgraph's division order (the best deterministic path — local's or naive1's,
// BestDeterministicPath — restricted to the subgraph) from the same buffer state. That order is
// also the starting path_list_min, so a subgraph's result never costs more than that order of it
// from the same state; and when the joined intact_path_list still loads more than the whole
// order, the order is returned, so ant never predicts more I/O than local or naive1.
//
// Deterministic for a seed whatever the thread count: ant k of iteration t of subgraph g draws
// from its own generator seeded by (seed, g, t, k); every ant of an iteration sees the same
// pheromone; deposits and the choice of the minimum go in ant order (ties to the lower ant).
// Cost per ant: O(n²) for n vertices in the subgraph, plus the simulator's.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>
#include <utility>

#include "ooc/format/error.h"
#include "ooc/shade/core/buffer_simulator.h"
#include "ooc/shade/strategies/strategy.h"
#include "strategy_internal.h"

namespace ooc::shade {
namespace {

constexpr std::uint32_t kNone = BufferSimulator::kNone;

// A fixed set of threads that run `job(thread, item)` for item 0 .. count-1; the calling
// thread is thread 0 and takes part. Exceptions from a job are rethrown by Run.
class WorkerPool {
 public:
  explicit WorkerPool(unsigned threads) {
    for (unsigned t = 1; t < threads; ++t) workers_.emplace_back([this, t] { Loop(t); });
  }
  ~WorkerPool() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    wake_.notify_all();
    for (auto& w : workers_) w.join();
  }
  void Run(std::uint32_t count, const std::function<void(unsigned, std::uint32_t)>& job) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      job_ = &job;
      count_ = count;
      next_ = 0;
      busy_ = unsigned(workers_.size());
      ++generation_;
    }
    wake_.notify_all();
    Work(0);
    std::unique_lock<std::mutex> lock(mutex_);
    done_.wait(lock, [&] { return busy_ == 0; });
    job_ = nullptr;
    if (error_) std::rethrow_exception(std::exchange(error_, nullptr));
  }

 private:
  void Work(unsigned t) {
    for (std::uint32_t item = next_++; item < count_; item = next_++) {
      try {
        (*job_)(t, item);
      } catch (...) {
        std::lock_guard<std::mutex> lock(mutex_);
        if (!error_) error_ = std::current_exception();
      }
    }
  }
  void Loop(unsigned t) {
    std::uint64_t seen = 0;
    for (;;) {
      {
        std::unique_lock<std::mutex> lock(mutex_);
        wake_.wait(lock, [&] { return stop_ || generation_ != seen; });
        if (stop_) return;
        seen = generation_;
      }
      Work(t);
      std::lock_guard<std::mutex> lock(mutex_);
      if (--busy_ == 0) done_.notify_one();
    }
  }

  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable wake_, done_;
  const std::function<void(unsigned, std::uint32_t)>* job_ = nullptr;
  std::uint32_t count_ = 0;
  std::atomic<std::uint32_t> next_{0};
  unsigned busy_ = 0;
  std::uint64_t generation_ = 0;
  bool stop_ = false;
  std::exception_ptr error_;
};

// What the ants of one subgraph share, read-only while they run.
struct Subgraph {
  std::vector<std::uint32_t> vertices;       // global ids, in the division (naive1) order
  std::vector<double> f_sub, f_mesh, f_far;  // per local vertex: f(M_c), f(S_c), f(VertexBytes)
  std::vector<double> pheromone;             // n×n, [w * n + c]: edge w -> c
  // pheromone^β of the edges that have any, by source: row w is
  // beta_entries[beta_offsets[w] .. beta_offsets[w + 1]) (most pairs are no edge).
  std::vector<std::uint32_t> beta_offsets;
  std::vector<std::pair<std::uint32_t, double>> beta_entries;
};

struct AntResult {
  std::vector<std::uint32_t> path;           // global ids
  std::uint64_t cost = 0;                    // bytes the simulator loaded
  std::vector<std::uint32_t> deposit_edges;  // w * n + c, one per deposit
};

// Per-thread scratch.
struct AntContext {
  explicit AntContext(const BufferSimulator& base) : sim(base) {}
  BufferSimulator sim;
  std::vector<std::uint32_t> unvisited, own;
  std::vector<std::uint8_t> own_in_core;
  std::vector<double> pheromone_sum, weight;
};

std::uint64_t Mix(std::uint64_t a, std::uint64_t b) {
  std::uint64_t s = a ^ (b + 0x9E3779B97F4A7C15ull + (a << 6) + (a >> 2));
  return detail::NextRandom(s);
}

// One ant: from ctx.sim's state (the checkpoint) through every vertex of the subgraph.
void RunAnt(AntContext& ctx, const TravelGraph& graph, const Subgraph& sub, std::uint64_t seed,
            AntResult& out) {
  const std::uint32_t n = std::uint32_t(sub.vertices.size());
  BufferSimulator& sim = ctx.sim;
  ctx.unvisited.resize(n);
  for (std::uint32_t c = 0; c < n; ++c) ctx.unvisited[c] = c;
  ctx.own.clear();
  ctx.own_in_core.assign(n, 0);
  ctx.pheromone_sum.assign(n, 0.0);
  ctx.weight.resize(n);
  out.path.clear();
  out.deposit_edges.clear();
  out.cost = 0;
  std::uint64_t rng = seed;

  auto draw = [&]() -> std::uint32_t {  // RANDOMSELECT: an index into ctx.unvisited
    const std::uint32_t w_count = sim.in_core_vertex_count();
    double total = 0;
    std::uint32_t first_allowed = kNone;
    for (std::uint32_t k = 0; k < ctx.unvisited.size(); ++k) {
      const std::uint32_t c = ctx.unvisited[k];
      const std::uint32_t v = sub.vertices[c];
      double p = 0;
      if (sim.CanSwapIn(v)) {
        if (first_allowed == kNone) first_allowed = k;
        const TravelVertex& t = graph.vertices[v];
        const std::uint32_t a = sim.InCoreVerticesOfLightBlock(graph.LightBlockOf(v));
        const std::uint32_t b = sim.InCoreVerticesOfMeshBlock(t.mesh_block);
        p = (a + b == 0 || w_count == 0) ? sub.f_far[c] : a * sub.f_sub[c] + b * sub.f_mesh[c];
        p += std::max(0.0, ctx.pheromone_sum[c]);
        if (!std::isfinite(p)) p = 0;
      }
      ctx.weight[k] = p;
      total += p;
    }
    OOC_CHECK(first_allowed != kNone);  // the subgraph never strands an open submatrix
    if (!(total > 0) || !std::isfinite(total)) return first_allowed;
    double r = detail::NextUnit(rng) * total;
    std::uint32_t last_positive = first_allowed;
    for (std::uint32_t k = 0; k < ctx.unvisited.size(); ++k) {
      if (ctx.weight[k] <= 0) continue;
      last_positive = k;
      if (r < ctx.weight[k]) return k;
      r -= ctx.weight[k];
    }
    return last_positive;  // rounding left r past the end
  };

  // RANDOM start among the allowed vertices.
  std::uint32_t pick = kNone;
  {
    std::uint32_t allowed = 0;
    for (std::uint32_t k = 0; k < n; ++k) allowed += sim.CanSwapIn(sub.vertices[k]);
    OOC_CHECK(allowed > 0);
    std::uint32_t target = std::uint32_t(((detail::NextRandom(rng) >> 32) * allowed) >> 32);
    for (std::uint32_t k = 0; k < n; ++k) {
      if (!sim.CanSwapIn(sub.vertices[k])) continue;
      if (target-- == 0) {
        pick = k;
        break;
      }
    }
  }
  for (;;) {
    const std::uint32_t u = ctx.unvisited[pick];
    ctx.unvisited[pick] = ctx.unvisited.back();
    ctx.unvisited.pop_back();
    out.cost += sim.SwapIn(sub.vertices[u]);
    out.path.push_back(sub.vertices[u]);
    // Own in-core vertices that the swap-in evicted leave W and take their pheromone with them.
    for (std::uint32_t w : ctx.own) {
      if (!ctx.own_in_core[w]) continue;
      if (!sim.InCoreVertex(sub.vertices[w])) {
        ctx.own_in_core[w] = 0;
        for (std::uint32_t e = sub.beta_offsets[w]; e < sub.beta_offsets[w + 1]; ++e) {
          ctx.pheromone_sum[sub.beta_entries[e].first] -= sub.beta_entries[e].second;
        }
      } else {
        const TravelVertex& a = graph.vertices[sub.vertices[w]];
        const TravelVertex& b = graph.vertices[sub.vertices[u]];
        const bool edge =
            a.submatrix == b.submatrix || (a.mesh_block != kNoMeshBlock && a.mesh_block == b.mesh_block);
        if (edge) out.deposit_edges.push_back(w * n + u);
      }
    }
    ctx.own.push_back(u);
    ctx.own_in_core[u] = 1;
    for (std::uint32_t e = sub.beta_offsets[u]; e < sub.beta_offsets[u + 1]; ++e) {
      ctx.pheromone_sum[sub.beta_entries[e].first] += sub.beta_entries[e].second;
    }
    if (ctx.unvisited.empty()) break;
    pick = draw();
  }
}

double MeanBlockBytes(const TravelGraph& graph) {
  if (graph.block_count() == 0) return 1;
  return std::max(1.0, double(graph.TotalBlockBytes()) / graph.block_count());
}

}  // namespace

std::vector<std::vector<std::uint32_t>> DivideIntoSubgraph(const TravelGraph& graph,
                                                           std::span<const std::uint32_t> order,
                                                           std::uint32_t max_size) {
  OOC_CHECK(max_size >= 1);
  // Submatrices go into subgraphs whole, in the order of their first vertex in `order`; a
  // subgraph lists its vertices in the order they have in `order` (so with naive1's order, which
  // keeps each submatrix consecutive, the subgraphs are consecutive pieces of it).
  constexpr std::uint32_t kUnassigned = 0xFFFFFFFFu;
  std::vector<std::vector<std::uint32_t>> runs(graph.submatrix_count());  // each in `order`'s order
  std::vector<std::uint32_t> first_seen;
  for (std::uint32_t v : order) {
    const std::uint32_t i = graph.vertices[v].submatrix;
    if (runs[i].empty()) first_seen.push_back(i);
    runs[i].push_back(v);
  }
  std::vector<std::uint32_t> group_of(graph.submatrix_count(), kUnassigned);
  std::vector<std::uint32_t> piece_of(graph.vertex_count(), kUnassigned);  // for split submatrices
  std::uint32_t groups = 0, group_size = 0;
  for (std::uint32_t i : first_seen) {
    const std::uint32_t size = std::uint32_t(runs[i].size());
    if (size > max_size) {
      // A submatrix of its own, cut into pieces of max_size in the order of `order`.
      if (group_size > 0) ++groups;
      group_of[i] = groups;
      for (std::uint32_t k = 0; k < size; ++k) piece_of[runs[i][k]] = groups + k / max_size;
      groups += (size + max_size - 1) / max_size;
      group_size = 0;
      continue;
    }
    if (group_size > 0 && group_size + size > max_size) {
      ++groups;
      group_size = 0;
    }
    group_of[i] = groups;
    group_size += size;
  }
  if (group_size > 0) ++groups;
  std::vector<std::vector<std::uint32_t>> out(groups);
  for (std::uint32_t v : order) {
    const std::uint32_t piece = piece_of[v];
    out[piece != kUnassigned ? piece : group_of[graph.vertices[v].submatrix]].push_back(v);
  }
  return out;
}

std::vector<std::uint32_t> AntColony(const TravelGraph& graph, const StrategyParams& params) {
  // DIVIDEINTOSUBGRAPH over the best deterministic order (local's or naive1's path, whichever
  // the simulator predicts to load less): its submatrix order is the best we have.
  if (graph.vertex_count() == 0) return {};
  return detail::AntColonyFrom(graph, params, detail::BestDeterministicPath(graph, params).path);
}

namespace detail {

std::vector<std::uint32_t> AntColonyFrom(const TravelGraph& graph, const StrategyParams& params,
                                         std::vector<std::uint32_t> order) {
  const std::uint32_t n_all = graph.vertex_count();
  if (n_all == 0) return {};
  OOC_CHECK(order.size() == n_all);
  const BufferSimulatorOptions sim_options = SearchSimulatorOptions(params);
  BufferSimulator base(graph, sim_options);  // the state after intact_path_list
  const auto subgraphs = DivideIntoSubgraph(graph, order, params.subgraph_size);

  const double theta = params.theta > 0 ? params.theta : MeanBlockBytes(graph);
  const double gamma = params.gamma > 0 ? params.gamma : theta / 64;
  auto f = [&](std::uint64_t dist) { return std::pow(theta / (double(dist) + gamma), params.alpha); };

  const unsigned hw = std::max(1u, std::thread::hardware_concurrency());
  const unsigned threads =
      std::max(1u, std::min<unsigned>(params.threads ? params.threads : hw, params.ants));
  std::vector<AntContext> contexts;
  contexts.reserve(threads);
  for (unsigned t = 0; t < threads; ++t) contexts.emplace_back(base);
  WorkerPool pool(threads);
  std::vector<AntResult> results(params.ants);

  std::vector<std::uint32_t> intact_path;
  intact_path.reserve(n_all);
  auto append_everywhere = [&](const std::vector<std::uint32_t>& path) {
    for (std::uint32_t v : path) base.SwapIn(v);
    for (AntContext& c : contexts)
      for (std::uint32_t v : path) c.sim.SwapIn(v);
    intact_path.insert(intact_path.end(), path.begin(), path.end());
  };

  // --ant-max-steps: the draws so far (an iteration of a subgraph of n vertices: ants x n draws
  // over up to n candidates each). An iteration that would pass the cap does not run, and every
  // subgraph from there keeps its best path so far: its division order (or, where that does not
  // fit, one iteration's best ant, run whatever the cap).
  std::uint64_t steps = 0;
  Subgraph sub;
  for (std::uint32_t g = 0; g < subgraphs.size(); ++g) {
    sub.vertices = subgraphs[g];
    const std::uint32_t n = std::uint32_t(sub.vertices.size());
    if (n <= 1) {
      append_everywhere(sub.vertices);
      continue;
    }
    // COST of the division order from this state: the first path_list_min.
    // (Any order that came from a strategy honouring CanSwapIn passes it here too: this
    // subgraph's open submatrices are a subset of those that order had open.)
    base.Checkpoint();
    std::uint64_t cost_min = 0;
    bool division_fits = true;
    for (std::uint32_t v : sub.vertices) {
      if (!base.CanSwapIn(v)) {
        division_fits = false;
        break;
      }
      cost_min += base.SwapIn(v);
    }
    base.Rollback();
    base.EndCheckpoint();
    std::vector<std::uint32_t> path_min = sub.vertices;
    if (!division_fits) {
      cost_min = ~std::uint64_t{0};
      path_min.clear();
    }
    const std::uint64_t cost_ref = division_fits ? cost_min : 0;

    sub.f_sub.resize(n);
    sub.f_mesh.resize(n);
    sub.f_far.resize(n);
    for (std::uint32_t c = 0; c < n; ++c) {
      const TravelVertex& t = graph.vertices[sub.vertices[c]];
      sub.f_sub[c] = f(graph.MeshBytesOrZero(t.mesh_block));
      sub.f_mesh[c] = f(graph.LightBytesOfSubmatrix(t.submatrix));
      sub.f_far[c] = f(graph.VertexBytes(sub.vertices[c]));
    }
    sub.pheromone.assign(std::size_t(n) * n, 0.0);
    sub.beta_offsets.assign(n + 1, 0);
    sub.beta_entries.clear();

    for (AntContext& c : contexts) c.sim.Checkpoint();
    for (std::uint32_t it = 0; it < params.ant_iterations; ++it) {
      const std::uint64_t iteration_steps = std::uint64_t(params.ants) * n * n;
      if (params.ant_max_steps != 0 && steps + iteration_steps > params.ant_max_steps && !path_min.empty())
        break;
      steps += iteration_steps;
      const std::function<void(unsigned, std::uint32_t)> job = [&](unsigned t, std::uint32_t k) {
        AntContext& ctx = contexts[t];
        RunAnt(ctx, graph, sub, Mix(Mix(Mix(params.seed, g), it), k), results[k]);
        ctx.sim.Rollback();
      };
      pool.Run(params.ants, job);
      // UPDATEPHEROMONE.
      for (double& p : sub.pheromone) p *= 1.0 - params.evaporation;
      for (std::uint32_t k = 0; k < params.ants; ++k) {
        const AntResult& r = results[k];
        const double delta = (double(cost_ref) + theta) / (double(r.cost) + theta);
        for (std::uint32_t e : r.deposit_edges) sub.pheromone[e] += delta;
        if (r.cost < cost_min || path_min.empty()) {
          cost_min = r.cost;
          path_min = r.path;
        }
      }
      sub.beta_entries.clear();
      for (std::uint32_t w = 0; w < n; ++w) {
        sub.beta_offsets[w] = std::uint32_t(sub.beta_entries.size());
        for (std::uint32_t c = 0; c < n; ++c) {
          const double ph = sub.pheromone[std::size_t(w) * n + c];
          if (ph > 0) sub.beta_entries.push_back({c, std::pow(ph, params.beta)});
        }
      }
      sub.beta_offsets[n] = std::uint32_t(sub.beta_entries.size());
    }
    for (AntContext& c : contexts) c.sim.EndCheckpoint();
    append_everywhere(path_min);
  }
  OOC_CHECK(intact_path.size() == n_all);
  // Carrying the buffer state across subgraphs makes the joined path differ from the division
  // order even where each subgraph kept its part of it; keep that order when it loads less
  // under the eviction the scheduler will run (the ants searched under LRU).
  const BufferSimulatorOptions final_options = SimulatorOptions(params);
  const std::optional<SimulationStats> ordered = PredictPath(graph, order, final_options);
  const std::optional<SimulationStats> joined = PredictPath(graph, intact_path, final_options);
  OOC_CHECK(joined.has_value());  // every ant honours CanSwapIn
  if (ordered && ordered->bytes_loaded < joined->bytes_loaded) return order;
  return intact_path;
}

}  // namespace detail
}  // namespace ooc::shade
