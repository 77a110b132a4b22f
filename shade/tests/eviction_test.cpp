// Eviction policies (eviction.h): NextUses, the farthest-next-use order, and MIN in the real
// buffer and the scheduler, against LRU on a path where LRU is at its worst, and min's prefetch
// rule (PrefetchDoesNoHarm).
#include "ooc/shade/core/eviction.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "ooc/format/error.h"
#include "ooc/shade/core/block_residency.h"
#include "ooc/shade/core/buffer_simulator.h"
#include "ooc/shade/core/scheduler.h"
#include "ooc/shade/strategies/strategy.h"
#include "strategy_test_graphs.h"

namespace ooc::shade {
namespace {

TEST(Eviction, ParsesItsNamesAndRejectsOthers) {
  EXPECT_EQ(ParseEviction("lru"), Eviction::kLru);
  EXPECT_EQ(ParseEviction("min"), Eviction::kMin);
  EXPECT_STREQ(EvictionName(Eviction::kMin), "min");
  EXPECT_STREQ(EvictionName(Eviction::kLru), "lru");
  try {
    ParseEviction("fifo");
    FAIL() << "fifo was accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadArguments);
    EXPECT_NE(std::string(e.what()).find("--eviction"), std::string::npos) << e.what();
  }
}

// Two submatrices with light blocks 0 and 1 over mesh blocks 0 and 1, and one without mesh block.
TravelGraph SmallGraph() {
  return BuildGraph(std::vector<TravelVertex>{{0, 0}, {0, 1}, {1, 0}, {1, 1}, {2, kNoMeshBlock}},
                    {10, 20, 30}, {0, 0, 0}, {100, 200});
}

TEST(Eviction, NextUsesPointAtTheNextPositionReadingTheSameBlock) {
  const TravelGraph g = SmallGraph();
  // Positions: 0 (0,0)  1 (1,0)  2 (0,1)  3 (2,-)  4 (1,1)
  const std::vector<std::uint32_t> path = {0, 2, 1, 4, 3};
  const std::vector<std::uint32_t> next = NextUses(g, path);
  ASSERT_EQ(next.size(), 10u);
  EXPECT_EQ(next[0], 2u);          // light block 0 again at position 2
  EXPECT_EQ(next[1], 1u);          // mesh block 0 at position 1
  EXPECT_EQ(next[2], 4u);          // light block 1 at position 4
  EXPECT_EQ(next[3], kNeverUsed);  // mesh block 0 not again
  EXPECT_EQ(next[4], kNeverUsed);  // light block 0 not again
  EXPECT_EQ(next[5], 4u);          // mesh block 1 at position 4
  EXPECT_EQ(next[6], kNeverUsed);  // light block 2 only here
  EXPECT_EQ(next[7], kNeverUsed);  // no mesh block
  EXPECT_EQ(next[8], kNeverUsed);
  EXPECT_EQ(next[9], kNeverUsed);
}

TEST(Eviction, FarthestNextUsePopsTheFarthestThenTheLargerKey) {
  FarthestNextUse f(8);
  f.Insert(1, 10);
  f.Insert(2, kNeverUsed);
  f.Insert(3, 40);
  f.Insert(5, kNeverUsed);
  f.Insert(6, 5);
  EXPECT_TRUE(f.Contains(3));
  EXPECT_TRUE(f.Remove(3));
  EXPECT_FALSE(f.Remove(3));
  EXPECT_FALSE(f.Contains(3));
  EXPECT_EQ(f.size(), 4u);
  EXPECT_EQ(f.PopFarthest(), 5u);  // never used again, larger key
  EXPECT_EQ(f.PopFarthest(), 2u);
  EXPECT_EQ(f.PopFarthest(), 1u);
  EXPECT_EQ(f.PopFarthest(), 6u);
  EXPECT_EQ(f.PopFarthest(), std::nullopt);
  f.Insert(3, 7);  // a removed key can come back
  EXPECT_EQ(f.PopFarthest(), 3u);
}

// The real buffer under MIN gives up the block used farthest ahead even when LRU would keep it.
TEST(Eviction, BlockResidencyEvictsTheBlockUsedFarthestAhead) {
  const TravelGraph g = SmallGraph();
  BlockResidency r(g, 330, 0, Eviction::kMin);
  auto load = [&](BlockId b, std::uint32_t next_use) {
    r.Lock(b, next_use);
    r.BeginLoad(b, 4096);
    r.CompleteLoad(b);
    r.Unlock(b);
  };
  load(MeshBlockId(1), 9);   // used again at position 9: the oldest, LRU's victim
  load(MeshBlockId(0), 50);  // used again only at 50
  EXPECT_TRUE(r.evictable(MeshBlockId(0)));
  EXPECT_TRUE(r.lru().Order().empty()) << "under MIN the LRU is not kept";
  EXPECT_EQ(r.free_bytes(), 30u);
  const auto evicted = r.MakeRoom(100);
  ASSERT_EQ(evicted.size(), 1u);
  EXPECT_EQ(evicted[0], MeshBlockId(0));
  EXPECT_TRUE(r.descriptor(MeshBlockId(1)).resident());
  // A lock takes a block out of the evictable set whatever its next use.
  r.Lock(MeshBlockId(1), kNeverUsed);
  EXPECT_FALSE(r.evictable(MeshBlockId(1)));
  EXPECT_EQ(r.evictable_bytes(), 0u);
}

// Submatrix after submatrix, each reading mesh blocks 0..5 in turn, with room for five mesh
// blocks and one vertex prefetched: LRU's worst case (every mesh block was the one evicted just
// before it is needed), where MIN keeps most of them. (With room for only as many blocks as the
// prefetch locks, no policy has a choice.) The simulator agrees with the scheduler on both.
TEST(Eviction, MinLoadsFarLessThanLruOnACyclicPath) {
  constexpr std::uint32_t kSubmatrices = 30, kMeshes = 6;
  std::vector<TravelVertex> vertices;
  for (std::uint32_t i = 0; i < kSubmatrices; ++i)
    for (std::uint32_t j = 0; j < kMeshes; ++j) vertices.push_back({i, j});
  const TravelGraph g =
      BuildGraph(vertices, std::vector<std::uint64_t>(kSubmatrices, 1),
                 std::vector<std::uint64_t>(kSubmatrices, 1), std::vector<std::uint64_t>(kMeshes, 1000));
  std::vector<std::uint32_t> path;  // submatrix-major, mesh blocks 0,1,2,3 each time
  for (std::uint32_t i = 0; i < kSubmatrices; ++i)
    for (std::uint32_t j = 0; j < kMeshes; ++j)
      for (std::uint32_t v = 0; v < g.vertex_count(); ++v)
        if (g.vertices[v].submatrix == i && g.vertices[v].mesh_block == j) path.push_back(v);
  ASSERT_EQ(path.size(), g.vertex_count());
  // Five mesh blocks, two light blocks and a state: no room for the sixth mesh block.
  const std::uint64_t budget = 5 * 1000 + 2 + 1 + 100;
  std::uint64_t mesh_loads[2] = {0, 0};
  for (Eviction e : {Eviction::kLru, Eviction::kMin}) {
    SCOPED_TRACE(EvictionName(e));
    testing::NullBackend backend;
    const SchedulerStats s = OutOfCoreShading(g, path, backend, {budget, 0, nullptr, 1, e});
    const auto predicted = PredictPath(g, path, {budget, 0, 1, e});
    ASSERT_TRUE(predicted.has_value());
    EXPECT_EQ(predicted->bytes_loaded, s.residency.bytes_loaded);
    EXPECT_EQ(predicted->evictions, s.residency.evictions);
    mesh_loads[e == Eviction::kMin] = s.residency.bytes_loaded / 1000;  // light blocks are 1 B
  }
  EXPECT_EQ(mesh_loads[0], kSubmatrices * kMeshes) << "LRU misses every mesh block";
  EXPECT_LT(mesh_loads[1], kSubmatrices * kMeshes / 2);
}

// Sample windows hand their blocks on (render.cpp): a second run over the same graph that
// starts from what the first left resident (SchedulerOptions::resident) loads less than the
// first, nothing at a budget that holds every block, and exactly what the simulator predicts from
// the same carried keys (BufferSimulator::Adopt), which also ends with the same resident blocks.
TEST(Eviction, CarriedBlocksAreNotLoadedAgainAndTheSimulatorAgrees) {
  const TravelGraph g = testing::CoherentGraph(60, 20, 3, 11, 50, 3);
  const std::vector<std::uint32_t> path = SearchTravelPath(g, Strategy::kNaive1, {});
  std::uint64_t states = 0;
  for (std::uint64_t b : g.state_bytes) states += b;
  const std::uint64_t reserve = 300;
  for (Eviction e : {Eviction::kLru, Eviction::kMin}) {
    for (std::uint64_t budget : {reserve + g.TotalBlockBytes() + states, reserve + g.TotalBlockBytes() / 3}) {
      SCOPED_TRACE(std::string(EvictionName(e)) + " budget " + std::to_string(budget));
      ASSERT_GE(budget, BlockResidency::LargestVertexNeed(g, reserve) + 2 * 2100);
      testing::NullBackend backend;
      SchedulerOptions options{budget, reserve, nullptr, 8, e};
      Scheduler first(g, path, backend, options);
      const SchedulerStats one = first.Run();
      const std::vector<CarriedBlock> carried = first.residency().ResidentBlocks();
      ASSERT_FALSE(carried.empty());
      options.resident = carried;
      Scheduler second(g, path, backend, options);
      const SchedulerStats two = second.Run();
      EXPECT_LT(two.residency.bytes_loaded, one.residency.bytes_loaded);
      EXPECT_LE(two.residency.peak_bytes, budget);
      if (budget > reserve + g.TotalBlockBytes()) {
        EXPECT_EQ(two.residency.loads, 0u) << "every block stayed";
      }

      std::vector<std::uint32_t> keys, after;
      for (const CarriedBlock& c : carried) keys.push_back(g.BlockKey(c.block));
      const BufferSimulatorOptions sim{budget, reserve, 8, e};
      const auto predicted = PredictPath(g, path, sim, keys, &after);
      ASSERT_TRUE(predicted.has_value());
      EXPECT_EQ(predicted->bytes_loaded, two.residency.bytes_loaded);
      EXPECT_EQ(predicted->evictions, two.residency.evictions);
      EXPECT_EQ(predicted->peak_bytes, two.residency.peak_bytes);
      std::vector<std::uint32_t> left;
      for (const CarriedBlock& c : second.residency().ResidentBlocks()) left.push_back(g.BlockKey(c.block));
      EXPECT_EQ(after, left) << "the simulator ends with the scheduler's resident blocks, in its order";
      // And from an empty device the simulator's end state is the first run's.
      std::vector<std::uint32_t> first_after;
      ASSERT_TRUE(PredictPath(g, path, sim, {}, &first_after).has_value());
      EXPECT_EQ(first_after, keys);
    }
  }
}

// The locked-next-use multiset behind min's prefetch rule.
TEST(Eviction, LockedNextUsesTracksTheLatestLockOfEachBlock) {
  LockedNextUses locked;
  EXPECT_EQ(locked.Largest(), 0u);
  locked.Lock(false, 0, 7);
  locked.Lock(false, 0, kNeverUsed);
  EXPECT_EQ(locked.Largest(), kNeverUsed);
  locked.Lock(true, kNeverUsed, 9);  // that block locked again, by a later position
  EXPECT_EQ(locked.Largest(), 9u);
  locked.Unlock(9);
  EXPECT_EQ(locked.Largest(), 7u);
  locked.Unlock(7);
  EXPECT_EQ(locked.Largest(), 0u);
}

// Prefetching one vertex ahead with room for three blocks of one size:
//   position 0 (light 0, mesh 0)  1 (light 0, mesh 1)  2 (light 1, mesh 1)  3 (light 1, mesh 0)
// While position 1 runs, position 2 needs light block 1 and the only evictable block is mesh
// block 0, needed again at 3. Light block 0, never used again, is still locked by position 1.
// Plain prefetching evicts mesh block 0 and reloads it (5 loads, as LRU does); min's rule waits
// until position 1 is done and then evicts light block 0 (4 loads, MIN without prefetch).
TEST(Eviction, MinPrefetchWaitsRatherThanEvictABlockNeededSooner) {
  const TravelGraph g = BuildGraph(std::vector<TravelVertex>{{0, 0}, {0, 1}, {1, 1}, {1, 0}},
                                   std::vector<std::uint64_t>{100, 100}, std::vector<std::uint64_t>{0, 0},
                                   std::vector<std::uint64_t>{100, 100});
  const std::vector<std::uint32_t> path = {0, 1, 2, 3};
  for (Eviction e : {Eviction::kLru, Eviction::kMin}) {
    SCOPED_TRACE(EvictionName(e));
    testing::NullBackend backend;
    const SchedulerStats s = OutOfCoreShading(g, path, backend, {300, 0, nullptr, 1, e});
    const auto predicted = PredictPath(g, path, {300, 0, 1, e});
    ASSERT_TRUE(predicted.has_value());
    EXPECT_EQ(predicted->bytes_loaded, s.residency.bytes_loaded);
    EXPECT_EQ(predicted->evictions, s.residency.evictions);
    const bool min = e == Eviction::kMin;
    EXPECT_EQ(s.residency.loads, min ? 4u : 5u);
    // Positions 0 and (under min) 2 are loaded in their turn; 1 and 3 while the one before runs.
    EXPECT_EQ(s.synchronous_vertices, min ? 2u : 1u);
    EXPECT_EQ(s.prefetched_vertices, min ? 2u : 3u);
  }
}

}  // namespace
}  // namespace ooc::shade
