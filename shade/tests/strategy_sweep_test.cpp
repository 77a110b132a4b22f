// SWEEP (strategy_sweep.cpp): batches of submatrices visited mesh block by mesh block.
#include <gtest/gtest.h>

#include <algorithm>
#include <ctime>
#include <queue>
#include <random>
#include <set>
#include <vector>

#include "../../src/strategies/strategy_internal.h"
#include "ooc/format/error.h"
#include "ooc/shade/core/block_residency.h"
#include "ooc/shade/core/buffer_simulator.h"
#include "ooc/shade/strategies/strategy.h"
#include "strategy_test_graphs.h"

namespace ooc::shade {
namespace {

using testing::CoherentGraph;
using testing::IsPermutation;

constexpr std::uint32_t kRefMaxMisfits = 64;
struct RefCandidate {
  std::uint64_t added;  // mesh bytes the submatrix would add to the batch
  std::uint32_t vertices;
  std::uint32_t submatrix;
  // std::priority_queue pops the largest: the largest is the fewest added bytes, then the most
  // vertices, then the lowest index.
  bool operator<(const RefCandidate& o) const {
    if (added != o.added) return added > o.added;
    if (vertices != o.vertices) return vertices < o.vertices;
    return submatrix > o.submatrix;
  }
};

// main@4635a9b's SweepWithRoom, verbatim but for the names: the paths the new one must give.
// The sweep with batches of at most `room` bytes of states and light blocks, a light block
// counted at `light_weight` of its bytes (a submatrix that alone needs more gets a batch of its
// own).
std::vector<std::uint32_t> ReferenceSweepWithRoom(const TravelGraph& graph, std::uint64_t free_bytes,
                                                  std::uint64_t room, double light_weight) {
  const std::uint32_t S = graph.submatrix_count(), M = graph.mesh_block_count(),
                      L = graph.light_block_count();
  std::vector<std::uint32_t> path;
  path.reserve(graph.vertex_count());

  std::vector<std::uint8_t> done(S, 0), in_batch(S, 0), covered(M, 0), resident(M, 0), light_in(L, 0);
  std::vector<std::uint64_t> added(S, 0);
  std::vector<std::uint32_t> demand(M, 0);  // vertices of submatrices not yet batched, per mesh block
  for (std::uint32_t j = 0; j < M; ++j) demand[j] = std::uint32_t(graph.VerticesOfMeshBlock(j).size());
  for (std::uint32_t i = 0; i < S; ++i)
    for (std::uint32_t v : graph.VerticesOfSubmatrix(i))
      added[i] += graph.MeshBytesOrZero(graph.vertices[v].mesh_block);
  std::priority_queue<RefCandidate> heap;
  auto push = [&](std::uint32_t i) {
    heap.push({added[i], std::uint32_t(graph.VerticesOfSubmatrix(i).size()), i});
  };
  // Mesh block j joins (or leaves) what the batch has in core: its submatrices' added bytes change.
  // A fall is pushed (the submatrix may now come first), once per submatrix after all the blocks
  // of a step changed (flush_falls); a rise is not pushed: the submatrix's older, smaller entry is
  // requeued at its current value when it reaches the top (below). Both pick what pushing every
  // change would, without the heap growing by every covered block's vertices at every step.
  std::vector<std::uint8_t> fell(S, 0);
  std::vector<std::uint32_t> falls;
  auto set_covered = [&](std::uint32_t j, bool on) {
    if (covered[j] == on) return;
    covered[j] = on;
    const std::uint64_t bytes = graph.mesh_block_bytes[j];
    for (std::uint32_t v : graph.VerticesOfMeshBlock(j)) {
      const std::uint32_t i = graph.vertices[v].submatrix;
      if (done[i]) continue;
      added[i] = on ? added[i] - bytes : added[i] + bytes;
      if (on && !fell[i]) {
        fell[i] = 1;
        falls.push_back(i);
      }
    }
  };
  auto flush_falls = [&] {
    for (std::uint32_t i : falls) {
      fell[i] = 0;
      if (!done[i]) push(i);
    }
    falls.clear();
  };
  for (std::uint32_t i = 0; i < S; ++i) push(i);

  std::uint32_t left = S;
  std::vector<std::uint32_t> batch, lights, misfits, order, fresh;
  std::vector<std::uint8_t> misfit(S, 0);  // in `misfits`: tried once this batch, not again
  std::vector<std::uint32_t> kept_list;    // the mesh blocks `resident` marks
  while (left > 0) {
    // Grow the batch.
    batch.clear();
    lights.clear();
    misfits.clear();
    std::uint64_t used = 0;
    std::uint32_t misfit_run = 0;
    while (!heap.empty() && misfit_run < kRefMaxMisfits) {
      const RefCandidate c = heap.top();
      heap.pop();
      const std::uint32_t i = c.submatrix;
      if (done[i] || c.added > added[i]) continue;  // stale: a smaller entry was pushed since
      if (c.added < added[i]) {                     // its bytes rose since: requeue it as it is now
        push(i);
        continue;
      }
      if (misfit[i]) continue;  // another entry of a candidate that did not fit: counted once
      const std::uint32_t l = graph.submatrix_light_block[i];
      const std::uint64_t need =
          graph.state_bytes[i] +
          (light_in[l] ? 0 : std::uint64_t(light_weight * double(graph.light_block_bytes[l])));
      if (!batch.empty() && used + need > room) {
        misfit[i] = 1;
        misfits.push_back(i);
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
      in_batch[i] = 1;
      --left;
      batch.push_back(i);
      for (std::uint32_t v : graph.VerticesOfSubmatrix(i)) {
        const std::uint32_t j = graph.vertices[v].mesh_block;
        if (j == kNoMeshBlock) continue;
        --demand[j];
        set_covered(j, true);
      }
      flush_falls();
    }
    OOC_CHECK(!batch.empty());
    for (std::uint32_t i : misfits) {
      misfit[i] = 0;
      push(i);
    }
    for (std::uint32_t l : lights) light_in[l] = 0;

    // The batch's mesh blocks: those left in core first, then by the demand of later batches.
    order.clear();
    fresh.clear();
    for (std::uint32_t i : batch)
      for (std::uint32_t v : graph.VerticesOfSubmatrix(i)) {
        const std::uint32_t j = graph.vertices[v].mesh_block;
        if (j == kNoMeshBlock) {
          path.push_back(v);  // needs only its light block
        } else if (covered[j] != 2) {
          (resident[j] ? order : fresh).push_back(j);
          covered[j] = 2;  // listed (still covered)
        }
      }
    std::sort(fresh.begin(), fresh.end(), [&](std::uint32_t a, std::uint32_t b) {
      return demand[a] != demand[b] ? demand[a] < demand[b] : a < b;
    });
    order.insert(order.end(), fresh.begin(), fresh.end());
    for (std::uint32_t j : order)
      for (std::uint32_t v : graph.VerticesOfMeshBlock(j))
        if (in_batch[graph.vertices[v].submatrix]) path.push_back(v);
    for (std::uint32_t i : batch) in_batch[i] = 0;

    // What stays in core for the next batch: the last blocks swept, as many as fit beside the
    // next batch's states (estimated by this batch's). Everything else the batch covered (its
    // union, and what the previous batch left) is uncovered again.
    for (std::uint32_t j : kept_list) resident[j] = 0;
    const std::vector<std::uint32_t> previous = std::move(kept_list);
    kept_list.clear();
    std::uint64_t kept = 0;
    for (std::size_t k = order.size(); k-- > 0;) {
      kept += graph.mesh_block_bytes[order[k]];
      if (kept + used > free_bytes) break;
      resident[order[k]] = 1;
      kept_list.push_back(order[k]);
    }
    for (const std::vector<std::uint32_t>* list : {&std::as_const(order), &previous})
      for (std::uint32_t j : *list) {
        if (covered[j] == 2) covered[j] = 1;
        set_covered(j, resident[j] != 0);
      }
    flush_falls();
  }
  OOC_CHECK(path.size() == graph.vertex_count());
  return path;
}

StrategyParams At(std::uint64_t budget, std::uint64_t reserve = 0) {
  StrategyParams p;
  p.buffer = {budget, reserve, 8};
  return p;
}

// `submatrices` submatrices that each touch every one of `meshes` mesh blocks of 1000 B: no
// order that finishes one submatrix before the next can keep the mesh blocks in core when the
// budget holds only two of them.
TravelGraph EverySubmatrixTouchesEveryMeshBlock(std::uint32_t submatrices, std::uint32_t meshes) {
  std::vector<TravelVertex> vertices;
  for (std::uint32_t i = 0; i < submatrices; ++i)
    for (std::uint32_t j = 0; j < meshes; ++j) vertices.push_back({i, j});
  return BuildGraph(vertices, std::vector<std::uint64_t>(submatrices, 100),
                    std::vector<std::uint64_t>(submatrices, 10), std::vector<std::uint64_t>(meshes, 1000));
}

TEST(StrategySweep, LoadsEachMeshBlockOncePerBatch) {
  // 8 submatrices x 16 mesh blocks. The budget: every state and light block (8 x 110 B) plus
  // three mesh blocks. One batch holds all submatrices, so every block is loaded once; naive1
  // and local, one submatrix after another with room for 2-3 mesh blocks, reload them.
  const TravelGraph g = EverySubmatrixTouchesEveryMeshBlock(8, 16);
  const StrategyParams p = At(8 * 110 + 3 * 1000 + 500);
  const auto sweep = SearchTravelPath(g, Strategy::kSweep, p);
  ASSERT_TRUE(IsPermutation(g, sweep));
  const auto swept = PredictPath(g, sweep, p.buffer);
  ASSERT_TRUE(swept.has_value());
  EXPECT_EQ(swept->bytes_loaded, g.TotalBlockBytes()) << "one batch: the compulsory I/O";
  for (Strategy s : {Strategy::kNaive1, Strategy::kLocal}) {
    const auto other = PredictPath(g, SearchTravelPath(g, s, p), p.buffer);
    ASSERT_TRUE(other.has_value());
    EXPECT_GT(other->bytes_loaded, 4 * g.TotalBlockBytes()) << StrategyName(s);
  }
  // Room for half the states beside two mesh blocks: two batches, each sweeping the 16 mesh
  // blocks (those the first leaves in core are not loaded again).
  const StrategyParams half = At(4 * 110 + 2 * 1000 + 100);
  const auto two = PredictPath(g, SearchTravelPath(g, Strategy::kSweep, half), half.buffer);

  ASSERT_TRUE(two.has_value());
  EXPECT_LE(two->bytes_loaded, 2 * 16 * 1000 + 8 * 100u);
  EXPECT_GT(two->bytes_loaded, 16 * 1000 + 8 * 100u);
}

TEST(StrategySweep, BatchesVisitTheirVerticesMeshBlockByMeshBlock) {
  const TravelGraph g = EverySubmatrixTouchesEveryMeshBlock(8, 16);
  const auto path = SearchTravelPath(g, Strategy::kSweep, At(8 * 110 + 3 * 1000 + 500));
  // One batch: each mesh block's 8 vertices are consecutive.
  for (std::size_t k = 0; k < path.size(); k += 8)
    for (std::size_t m = k; m < k + 8; ++m)
      EXPECT_EQ(g.vertices[path[m]].mesh_block, g.vertices[path[k]].mesh_block) << m;
}

// Every path passes the scheduler's up-front budget check, from the least budget up, with
// shared light blocks, vertices without mesh block and a reserve.
TEST(StrategySweep, PathsAlwaysFitTheBudget) {
  int checked = 0;
  for (std::uint32_t seed = 1; seed <= 6; ++seed) {
    const TravelGraph g = CoherentGraph(150, 40, 8, seed, 40 + 40 * seed, seed % 2 ? 1 : 4);
    const std::uint64_t reserve = 200, least = BlockResidency::LargestVertexNeed(g, reserve);
    for (double f : {0.0, 0.01, 0.05, 0.125, 0.5, 2.0}) {
      const StrategyParams p = At(least + std::uint64_t(f * double(g.TotalBlockBytes())), reserve);
      const auto path = SearchTravelPath(g, Strategy::kSweep, p);
      ASSERT_TRUE(IsPermutation(g, path)) << seed << " " << f;
      const auto predicted = PredictPath(g, path, p.buffer);
      ASSERT_TRUE(predicted.has_value()) << "seed " << seed << " fraction " << f;
      if (f >= 2.0) {
        EXPECT_EQ(predicted->bytes_loaded, g.TotalBlockBytes());
      }
      ++checked;
    }
  }
  EXPECT_EQ(checked, 36);
}

// The transposed batches: 20 submatrices, each with its own light block of 40 B and a state of
// 1 B, all touching the same 4 mesh blocks of 100 B. The budget (470 B) holds the 4 mesh blocks,
// every state and one light block. A batch of submatrices holds at most 6 light blocks beside
// two mesh blocks and sweeps the mesh blocks once per batch (or, overcommitted, reloads its light
// blocks); one batch of all 4 mesh blocks with the light blocks streaming past loads every block
// once.
TEST(StrategySweep, MeshBlockBatchesLetTheLightBlocksStreamPast) {
  std::vector<TravelVertex> vertices;
  for (std::uint32_t i = 0; i < 20; ++i)
    for (std::uint32_t j = 0; j < 4; ++j) vertices.push_back({i, j});
  const TravelGraph g = BuildGraph(vertices, std::vector<std::uint64_t>(20, 40),
                                   std::vector<std::uint64_t>(20, 1), std::vector<std::uint64_t>(4, 100));
  StrategyParams p = At(470);
  p.buffer.eviction = Eviction::kMin;
  const auto path = SearchTravelPath(g, Strategy::kSweep, p);
  ASSERT_TRUE(IsPermutation(g, path));
  const auto predicted = PredictPath(g, path, p.buffer);
  ASSERT_TRUE(predicted.has_value());
  EXPECT_EQ(predicted->bytes_loaded, g.TotalBlockBytes()) << "every block once";
  // Light block by light block: each submatrix's 4 vertices in a row.
  for (std::size_t k = 0; k < path.size(); k += 4)
    for (std::size_t m = k; m < k + 4; ++m)
      EXPECT_EQ(g.vertices[path[m]].submatrix, g.vertices[path[k]].submatrix) << m;
}

// The batches' greedy now keeps one heap entry per submatrix and touches only the submatrices
// not batched yet (strategy_sweep.cpp); it must build the paths the earlier version built, for
// every batch model Sweep tries.
TEST(StrategySweep, SamePathsAsTheEarlierGreedy) {
  std::vector<TravelGraph> graphs;
  for (std::uint32_t seed = 1; seed <= 4; ++seed) {
    graphs.push_back(CoherentGraph(300, 80, 12, seed, 50, seed));
    std::mt19937 rng(seed);
    std::vector<TravelVertex> vertices = testing::RandomVertices(200, 40, 10, rng);
    std::vector<std::uint64_t> sub(200), state(200), mesh(40);
    for (auto& b : sub) b = 100 + rng() % 400;
    for (auto& b : state) b = 20 + rng() % 200;
    for (auto& b : mesh) b = 500 + rng() % 1500;
    graphs.push_back(BuildGraph(vertices, sub, state, mesh));
  }
  graphs.push_back(EverySubmatrixTouchesEveryMeshBlock(8, 16));
  std::size_t compared = 0;
  for (const TravelGraph& g : graphs) {
    std::uint64_t max_mesh = 0;
    for (std::uint64_t b : g.mesh_block_bytes) max_mesh = std::max(max_mesh, b);
    for (std::uint64_t free_bytes :
         {g.TotalBlockBytes() / 32, g.TotalBlockBytes() / 8, g.TotalBlockBytes() / 2})
      for (double weight : {1.0, 0.5, 0.25})
        for (std::uint64_t room :
             {free_bytes > 2 * max_mesh ? free_bytes - 2 * max_mesh : 0, free_bytes / 4, free_bytes}) {
          const auto now = detail::SweepWithRoom(g, free_bytes, room, weight);
          ASSERT_TRUE(IsPermutation(g, now));
          ASSERT_EQ(now, ReferenceSweepWithRoom(g, free_bytes, room, weight))
              << "free " << free_bytes << " room " << room << " weight " << weight;
          ++compared;
        }
  }
  EXPECT_EQ(compared, graphs.size() * 27);
}

TEST(StrategySweep, DeterministicAndFastOnAHundredThousandVertices) {
  const TravelGraph g = testing::HundredThousandVertexGraph();
  const StrategyParams p = At(BlockResidency::LargestVertexNeed(g, 0) + g.TotalBlockBytes() / 64);
  // The search's own CPU time (it is single-threaded), not wall time: on a shared machine the wall
  // time of a 5 s search reached 12-19 s under other sessions' builds.
  const std::clock_t c0 = std::clock();
  const auto a = SearchTravelPath(g, Strategy::kSweep, p);
  const double s = double(std::clock() - c0) / CLOCKS_PER_SEC;
  EXPECT_TRUE(IsPermutation(g, a));
  EXPECT_EQ(a, SearchTravelPath(g, Strategy::kSweep, p));
  EXPECT_LT(s, 10.0) << "10^5 vertices must not take O(V^2)";
  EXPECT_TRUE(PredictPath(g, a, p.buffer).has_value());
}

}  // namespace
}  // namespace ooc::shade
