// SWEEP (strategy_sweep.cpp): batches of submatrices visited mesh block by mesh block.
#include <gtest/gtest.h>

#include <algorithm>
#include <ctime>
#include <set>
#include <vector>

#include "ooc/shade/core/block_residency.h"
#include "ooc/shade/core/buffer_simulator.h"
#include "ooc/shade/strategies/strategy.h"
#include "strategy_test_graphs.h"

namespace ooc::shade {
namespace {

using testing::CoherentGraph;
using testing::IsPermutation;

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
