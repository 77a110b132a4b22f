// BUILDGRAPH, the neighbour search (the paper's "Neighbor Searching in Graph") and the
// deterministic strategies (Algorithm 4).
#include "ooc/shade/strategies/strategy.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <random>
#include <set>
#include <vector>

#include "ooc/format/error.h"
#include "ooc/shade/core/travel_graph.h"
#include "strategy_test_graphs.h"

namespace ooc::shade {
namespace {

// A random graph: each submatrix gets 1..max_degree distinct mesh blocks, or (with a small
// probability) the single vertex (i, kNoMeshBlock). Sizes are random in [1, 1000].
TravelGraph RandomGraph(std::uint32_t submatrices, std::uint32_t mesh_blocks, std::uint32_t max_degree,
                        std::uint32_t seed) {
  std::mt19937 rng(seed);
  const std::vector<TravelVertex> vertices =
      testing::RandomVertices(submatrices, mesh_blocks, max_degree, rng);
  std::vector<std::uint64_t> sub(submatrices), state(submatrices), mesh(mesh_blocks);
  for (auto& b : sub) b = 1 + rng() % 1000;
  for (auto& b : state) b = 1 + rng() % 100;
  for (auto& b : mesh) b = 1 + rng() % 1000;
  return BuildGraph(vertices, sub, state, mesh);
}

using testing::IsPermutation;

constexpr Strategy kAll[] = {Strategy::kNaive1, Strategy::kNaive2, Strategy::kMst};

TEST(StrategyTravelGraph, EdgeWeightsAndNeighbours) {
  // Submatrix 0: mesh blocks 0, 1; submatrix 1: mesh block 1; submatrix 2: none.
  const std::vector<TravelVertex> vertices = {{0, 0}, {0, 1}, {1, 1}, {2, kNoMeshBlock}};
  const TravelGraph g = BuildGraph(vertices, {100, 200, 300}, {1, 2, 3}, {10, 20});
  EXPECT_EQ(g.vertex_count(), 4u);
  EXPECT_EQ(g.block_count(), 5u);
  EXPECT_EQ(g.EdgeWeight(0, 1), 20u);   // same submatrix: load mesh block 1
  EXPECT_EQ(g.EdgeWeight(1, 0), 10u);   // directed
  EXPECT_EQ(g.EdgeWeight(1, 2), 200u);  // same mesh block: load submatrix 1
  EXPECT_EQ(g.EdgeWeight(0, 2), 220u);  // nothing shared
  EXPECT_EQ(g.EdgeWeight(0, 3), 300u);  // no mesh block to load
  EXPECT_EQ(g.EdgeWeight(3, 0), 110u);
  EXPECT_EQ(g.EdgeWeight(2, 2), 0u);
  EXPECT_EQ(g.VertexBytes(3), 300u);
  EXPECT_EQ(g.TotalBlockBytes(), 630u);
  // Neighbours of (0,1): (0,0) via the submatrix (10), (1,1) via the mesh block (200).
  const std::vector<TravelNeighbor> expected = {{0, 10}, {2, 200}};
  EXPECT_EQ(g.Neighbors(1), expected);
  EXPECT_TRUE(g.Neighbors(3).empty());
  // CSR: the kNoMeshBlock vertex is in its submatrix's list and in no mesh list.
  ASSERT_EQ(g.VerticesOfSubmatrix(2).size(), 1u);
  EXPECT_EQ(g.VerticesOfSubmatrix(2)[0], 3u);
  EXPECT_EQ(g.mesh_vertices.size(), 3u);
  EXPECT_EQ(std::vector<std::uint32_t>(g.VerticesOfMeshBlock(1).begin(), g.VerticesOfMeshBlock(1).end()),
            (std::vector<std::uint32_t>{1, 2}));  // sorted by submatrix bytes: 100 < 200
}

TEST(StrategyTravelGraph, ListsAreSortedByWeightAndNeighboursAgreeWithEdgeWeight) {
  const TravelGraph g = RandomGraph(300, 80, 6, 7);
  for (std::uint32_t i = 0; i < g.submatrix_count(); ++i) {
    const auto list = g.VerticesOfSubmatrix(i);
    for (std::size_t k = 1; k < list.size(); ++k) {
      EXPECT_LE(g.MeshBytesOrZero(g.vertices[list[k - 1]].mesh_block),
                g.MeshBytesOrZero(g.vertices[list[k]].mesh_block));
    }
  }
  for (std::uint32_t v = 0; v < g.vertex_count(); v += 7) {
    const auto n = g.Neighbors(v);
    std::size_t brute = 0;
    for (std::uint32_t u = 0; u < g.vertex_count(); ++u) {
      const bool shares = u != v && (g.vertices[u].submatrix == g.vertices[v].submatrix ||
                                     (g.vertices[u].mesh_block != kNoMeshBlock &&
                                      g.vertices[u].mesh_block == g.vertices[v].mesh_block));
      brute += shares;
    }
    EXPECT_EQ(n.size(), brute);
    for (std::size_t k = 0; k < n.size(); ++k) {
      EXPECT_EQ(n[k].weight, g.EdgeWeight(v, n[k].vertex));
      if (k) {
        EXPECT_LE(n[k - 1].weight, n[k].weight);
      }
    }
  }
}

// Submatrices 0 and 1 read light block 0, submatrix 2 light block 1: the block is one block.
TEST(StrategyTravelGraph, SubmatricesSharingALightBlockShareTheBlock) {
  const TravelGraph g = BuildGraph(std::vector<TravelVertex>{{0, 0}, {1, 0}, {1, 1}, {2, 1}}, {0, 0, 1},
                                   {1000, 300}, {10, 10, 10}, {50, 70});
  EXPECT_EQ(g.light_block_count(), 2u);
  EXPECT_EQ(g.block_count(), 4u);
  BlockId b[2];
  ASSERT_EQ(g.BlocksOf(1, b), 2);
  EXPECT_EQ(b[0], LightBlockId(0));
  EXPECT_EQ(g.EdgeWeight(0, 1), 0u) << "same light block, same mesh block";
  EXPECT_EQ(g.EdgeWeight(0, 2), 70u) << "same light block: only the mesh block";
  EXPECT_EQ(g.EdgeWeight(2, 3), 300u) << "same mesh block: only the light block";
  EXPECT_EQ(g.EdgeWeight(1, 3), 370u);
  EXPECT_EQ(g.TotalBlockBytes(), 1000u + 300u + 50u + 70u) << "light block 0 counts once";
  EXPECT_EQ(g.VertexBytes(2), 1070u);
  // Neighbours through the light block reach the other submatrix's vertices; each vertex once.
  const auto n = g.Neighbors(0);
  ASSERT_EQ(n.size(), 2u);
  EXPECT_EQ(n[0], (TravelNeighbor{1, 0}));
  EXPECT_EQ(n[1], (TravelNeighbor{2, 70}));
  EXPECT_EQ(
      std::vector<std::uint32_t>(g.SubmatricesOfLightBlock(0).begin(), g.SubmatricesOfLightBlock(0).end()),
      (std::vector<std::uint32_t>{0, 1}));
  EXPECT_THROW(BuildGraph(std::vector<TravelVertex>{{0, 0}}, {2}, {1, 1}, {1}, {1}), Error)
      << "light block out of range";
}

TEST(StrategyTravelGraph, GraphNodeIdsRoundTrip) {
  const TravelVertex v{123456, 8190};
  EXPECT_EQ(DecodeGraphNode(EncodeGraphNode(v)), v);
  EXPECT_EQ(EncodeGraphNode({1, 0}), 1u << 13);
  EXPECT_EQ(DecodeGraphNode(0xFFFFFFFFu), (TravelVertex{kMaxNodeSubmatrices - 1, kNoMeshBlock}));
}

TEST(StrategyTravelGraph, BuildGraphRejectsBadInput) {
  auto code = [](auto f) {
    try {
      f();
    } catch (const Error& e) {
      return e.code();
    }
    return ExitCode::kOk;
  };
  EXPECT_EQ(code([] { BuildGraph(std::vector<TravelVertex>{{1, 0}}, {1}, {1}, {1}); }), ExitCode::kBadInput);
  EXPECT_EQ(code([] { BuildGraph(std::vector<TravelVertex>{{0, 1}}, {1}, {1}, {1}); }), ExitCode::kBadInput);
  EXPECT_EQ(code([] {
              BuildGraph(std::vector<TravelVertex>{{0, 0}, {0, 0}}, {1}, {1}, {1});
            }),
            ExitCode::kBadInput);
  EXPECT_EQ(code([] {
              BuildGraph(std::vector<TravelVertex>{{0, 0}}, {1, 2}, {1, 2}, {1});
            }),
            ExitCode::kBadInput)
      << "submatrix 1 has no vertex";
  EXPECT_EQ(code([] { BuildGraph(std::vector<TravelVertex>{{0, 0}}, {1}, {}, {1}); }), ExitCode::kBadInput);
  EXPECT_EQ(code([] {
              BuildGraph(std::vector<TravelVertex>{{0, 0}}, {std::uint64_t{1} << 60}, {1}, {1});
            }),
            ExitCode::kBadInput);
  EXPECT_EQ(code([] {
              BuildGraph(std::vector<TravelVertex>{{0, 0}}, {1}, {1},
                         std::vector<std::uint64_t>(kNoMeshBlock + 1, 1));
            }),
            ExitCode::kResourceLimit);
  EXPECT_EQ(code([] {
              BuildGraph(std::vector<TravelVertex>{{0, kNoMeshBlock}}, {1}, {1}, {});
            }),
            ExitCode::kOk);
}

// (The names local, ant, random and auto, and the parameters, are tested in
// strategy_local_test.cpp, StrategyParse.NamesParamsAndAuto.)
TEST(StrategyParse, NamesOfTheDeterministicStrategies) {
  EXPECT_EQ(ParseStrategy("naive1"), Strategy::kNaive1);
  EXPECT_EQ(ParseStrategy("naive2"), Strategy::kNaive2);
  EXPECT_EQ(ParseStrategy("mst"), Strategy::kMst);
  try {
    ParseStrategy("fastest");
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadArguments);
  }
  for (Strategy s : kAll) EXPECT_EQ(ParseStrategy(StrategyName(s)), s);
}

TEST(Strategy, EveryStrategyReturnsAPermutation) {
  for (std::uint32_t seed = 1; seed <= 6; ++seed) {
    const TravelGraph g = RandomGraph(40 + seed * 13, 3 + seed * 5, 5, seed);
    for (Strategy s : kAll) {
      const auto path = SearchTravelPath(g, s, {seed});
      EXPECT_TRUE(IsPermutation(g, path)) << StrategyName(s) << " seed " << seed;
    }
  }
  // Disconnected components and isolated kNoMeshBlock vertices need the RANDOM restart.
  const TravelGraph g =
      BuildGraph(std::vector<TravelVertex>{{0, 0}, {1, 1}, {2, kNoMeshBlock}, {3, 2}, {3, 3}}, {5, 5, 5, 5},
                 {1, 1, 1, 1}, {7, 7, 7, 7});
  for (Strategy s : kAll) EXPECT_TRUE(IsPermutation(g, SearchTravelPath(g, s, {3}))) << StrategyName(s);
  const TravelGraph empty = BuildGraph(std::vector<TravelVertex>{}, {}, {}, {});
  for (Strategy s : kAll) EXPECT_TRUE(SearchTravelPath(empty, s, {}).empty());
}

TEST(Strategy, DeterministicForASeed) {
  const TravelGraph g = RandomGraph(500, 120, 6, 11);
  for (Strategy s : kAll) {
    const auto a = SearchTravelPath(g, s, {42});
    EXPECT_EQ(a, SearchTravelPath(g, s, {42})) << StrategyName(s);
    bool some_seed_differs = false;
    for (std::uint64_t seed = 43; seed < 48; ++seed) some_seed_differs |= SearchTravelPath(g, s, {seed}) != a;
    EXPECT_TRUE(some_seed_differs) << StrategyName(s) << ": the seed must reach RANDOM";
  }
}

// naive1 exhausts a submatrix before it leaves it, so each submatrix's vertices are one run;
// naive2 does the same for each mesh block.
TEST(Strategy, NaiveStrategiesKeepTheirBlockConsecutive) {
  for (std::uint32_t seed = 1; seed <= 5; ++seed) {
    const TravelGraph g = RandomGraph(200, 40, 6, 100 + seed);
    for (bool naive1 : {true, false}) {
      const auto path = SearchTravelPath(g, naive1 ? Strategy::kNaive1 : Strategy::kNaive2, {seed});
      const std::uint32_t lists = naive1 ? g.submatrix_count() : g.mesh_block_count();
      std::vector<bool> closed(lists, false);
      std::uint32_t previous = kNoMeshBlock + 1;  // no list
      for (std::uint32_t v : path) {
        const std::uint32_t key = naive1 ? g.vertices[v].submatrix : g.vertices[v].mesh_block;
        if (key != previous && previous < lists) closed[previous] = true;
        if (key < lists) {
          EXPECT_FALSE(closed[key]) << (naive1 ? "submatrix " : "mesh block ") << key << " re-entered";
        }
        previous = key;
      }
    }
  }
}

// Inside a run, naive1's next vertex is SHORTESTEDGE among the unvisited vertices sharing the
// submatrix; when none is left and one shares the mesh block, the nearest of those.
TEST(Strategy, Naive1TakesTheShortestEdgeOfEachKind) {
  const TravelGraph g = RandomGraph(120, 30, 6, 5);
  const auto path = SearchTravelPath(g, Strategy::kNaive1, {9});
  std::vector<bool> visited(g.vertex_count(), false);
  for (std::size_t k = 0; k + 1 < path.size(); ++k) {
    visited[path[k]] = true;
    const TravelVertex& u = g.vertices[path[k]];
    std::uint64_t best_sub = UINT64_MAX, best_mesh = UINT64_MAX;
    for (std::uint32_t x = 0; x < g.vertex_count(); ++x) {
      if (visited[x]) continue;
      if (g.vertices[x].submatrix == u.submatrix) best_sub = std::min(best_sub, g.EdgeWeight(path[k], x));
      if (u.mesh_block != kNoMeshBlock && g.vertices[x].mesh_block == u.mesh_block) {
        best_mesh = std::min(best_mesh, g.EdgeWeight(path[k], x));
      }
    }
    const TravelVertex& next = g.vertices[path[k + 1]];
    if (best_sub != UINT64_MAX) {
      EXPECT_EQ(next.submatrix, u.submatrix) << "step " << k;
      EXPECT_EQ(g.EdgeWeight(path[k], path[k + 1]), best_sub) << "step " << k;
    } else if (best_mesh != UINT64_MAX) {
      EXPECT_EQ(next.mesh_block, u.mesh_block) << "step " << k;
      EXPECT_EQ(g.EdgeWeight(path[k], path[k + 1]), best_mesh) << "step " << k;
    }
  }
}

// mst's next vertex is the nearest unvisited vertex of all (SHORTESTEDGE over unvisited_list).
TEST(Strategy, MstTakesTheNearestUnvisitedVertex) {
  for (std::uint32_t seed = 1; seed <= 4; ++seed) {
    const TravelGraph g = RandomGraph(100, 25, 5, 200 + seed);
    const auto path = SearchTravelPath(g, Strategy::kMst, {seed});
    std::vector<bool> visited(g.vertex_count(), false);
    for (std::size_t k = 0; k + 1 < path.size(); ++k) {
      visited[path[k]] = true;
      std::uint64_t best = UINT64_MAX;
      for (std::uint32_t x = 0; x < g.vertex_count(); ++x) {
        if (!visited[x]) best = std::min(best, g.EdgeWeight(path[k], x));
      }
      EXPECT_EQ(g.EdgeWeight(path[k], path[k + 1]), best) << "seed " << seed << " step " << k;
    }
  }
}

// Two submatrices (1 B each) over mesh blocks A (10 B) and B (100 B), all four pairs. naive1
// must finish a submatrix first, so it loads A twice or B twice; mst stays on the cheap side
// and loads each mesh block once: 113 B against 122 B (or 212 B) whatever the start.
TEST(Strategy, MstLoadsLessThanNaive1OnAConstructedGraph) {
  const TravelGraph g =
      BuildGraph(std::vector<TravelVertex>{{0, 0}, {0, 1}, {1, 0}, {1, 1}}, {1, 1}, {0, 0}, {10, 100});
  for (std::uint64_t seed = 1; seed <= 16; ++seed) {
    const std::uint64_t mst = PathEdgeWeight(g, SearchTravelPath(g, Strategy::kMst, {seed}));
    const std::uint64_t naive1 = PathEdgeWeight(g, SearchTravelPath(g, Strategy::kNaive1, {seed}));
    EXPECT_EQ(mst, 113u) << "seed " << seed;
    EXPECT_LT(mst, naive1) << "seed " << seed;
  }
}

// 10^5 vertices: 25,000 submatrices of 4 vertices over 8,000 mesh blocks.
TEST(Strategy, HundredThousandVerticesInWellUnderASecond) {
  const TravelGraph g = testing::HundredThousandVertexGraph();
  ASSERT_EQ(g.vertex_count(), 100000u);
  for (Strategy s : kAll) {
    const auto start = std::chrono::steady_clock::now();
    const auto path = SearchTravelPath(g, s, {1});
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    EXPECT_TRUE(IsPermutation(g, path)) << StrategyName(s);
    EXPECT_LT(seconds, 0.5) << StrategyName(s);
  }
}

}  // namespace
}  // namespace ooc::shade
