// The host block cache: hits and misses, the budget never exceeded, MIN against LRU on a known
// future, deferral when the blocks in flight hold the pool, and the replay over the scheduler.
#include "ooc/shade/core/host_block_cache.h"

#include <gtest/gtest.h>

#include <random>
#include <vector>

#include "ooc/shade/core/block_residency.h"
#include "ooc/shade/strategies/strategy.h"
#include "strategy_test_graphs.h"

namespace ooc::shade {
namespace {

std::vector<HostBlockCost> Costs(std::size_t n, std::uint64_t kept, std::uint64_t in_flight) {
  return std::vector<HostBlockCost>(n, HostBlockCost{kept, kept, in_flight});
}

// Request then Complete each key in turn (one block in flight at a time).
void Stream(HostBlockCache& cache, const std::vector<std::uint32_t>& keys) {
  for (std::uint32_t k : keys) {
    ASSERT_NE(cache.Request(k), HostBlockCache::Outcome::kDeferred);
    EXPECT_TRUE(cache.Complete(k, nullptr).empty());
  }
}

TEST(HostBlockCache, NoBudgetKeepsNothing) {
  HostBlockCache cache(Costs(3, 100, 150), 0, Eviction::kMin);
  const std::vector<std::uint32_t> keys = {0, 1, 0, 2, 0};
  cache.SetFuture(keys);
  // Two in flight at once: the peak counts both; nothing is deferred without a budget.
  EXPECT_EQ(cache.Request(0), HostBlockCache::Outcome::kRead);
  EXPECT_EQ(cache.Request(1), HostBlockCache::Outcome::kRead);
  EXPECT_EQ(cache.stats().current_bytes, 300u);
  cache.Complete(0, nullptr);
  cache.Complete(1, nullptr);
  EXPECT_FALSE(cache.Cached(0));
  Stream(cache, {0, 2, 0});
  EXPECT_EQ(cache.stats().hits, 0u);
  EXPECT_EQ(cache.stats().misses, 5u);
  EXPECT_EQ(cache.stats().bytes_from_disk, 500u);
  EXPECT_EQ(cache.stats().peak_bytes, 300u);
  EXPECT_EQ(cache.stats().current_bytes, 0u);
}

TEST(HostBlockCache, HitsServeTheKeptData) {
  HostBlockCache cache(Costs(2, 100, 100), 1000, Eviction::kLru);
  cache.SetFuture({});
  EXPECT_EQ(cache.Request(0), HostBlockCache::Outcome::kRead);
  auto data = std::make_shared<int>(7);
  cache.Complete(0, data);
  EXPECT_TRUE(cache.Cached(0));
  EXPECT_EQ(cache.Request(0), HostBlockCache::Outcome::kHit);
  EXPECT_EQ(cache.Data(0), data);
  cache.Complete(0, nullptr);  // a hit keeps its own data
  EXPECT_EQ(cache.Data(0), data);
  EXPECT_EQ(cache.stats().hits, 1u);
  EXPECT_EQ(cache.stats().misses, 1u);
  EXPECT_EQ(cache.stats().bytes_from_disk, 100u);
}

// Keys 0, 1, 2 cycling through a cache of two: LRU misses every time, MIN keeps one of them.
TEST(HostBlockCache, MinBeatsLruOnACycle) {
  std::vector<std::uint32_t> keys;
  for (int r = 0; r < 10; ++r)
    for (std::uint32_t k = 0; k < 3; ++k) keys.push_back(k);
  HostBlockCache lru(Costs(3, 100, 100), 200, Eviction::kLru), min(Costs(3, 100, 100), 200, Eviction::kMin);
  lru.SetFuture(keys);
  min.SetFuture(keys);
  Stream(lru, keys);
  Stream(min, keys);
  EXPECT_EQ(lru.stats().hits, 0u);
  EXPECT_EQ(lru.stats().misses, 30u);
  // Belady on a cycle of 3 through 2 slots: one miss every other request after the first two.
  EXPECT_GE(min.stats().hits, 13u);
  EXPECT_LE(min.stats().peak_bytes, 200u);
  EXPECT_LE(lru.stats().peak_bytes, 200u);
}

// A stream that is not the future given: LRU from there on, the budget still kept.
TEST(HostBlockCache, WrongFutureFallsBackToLru) {
  HostBlockCache cache(Costs(3, 100, 100), 200, Eviction::kMin);
  cache.SetFuture({0, 1, 2});
  Stream(cache, {0, 2, 1, 0, 2, 1});
  EXPECT_EQ(cache.stats().misses + cache.stats().hits, 6u);
  EXPECT_LE(cache.stats().peak_bytes, 200u);
}

TEST(HostBlockCache, DefersWhileTheBlocksInFlightHoldThePool) {
  // Two blocks fit in flight at once (in flight 150 each, budget 300); the third waits.
  HostBlockCache cache(Costs(4, 100, 150), 300, Eviction::kMin);
  cache.SetFuture({0, 1, 2, 3});
  EXPECT_EQ(cache.Request(0), HostBlockCache::Outcome::kRead);
  EXPECT_EQ(cache.Request(1), HostBlockCache::Outcome::kRead);
  EXPECT_EQ(cache.Request(2), HostBlockCache::Outcome::kDeferred);
  EXPECT_EQ(cache.Request(3), HostBlockCache::Outcome::kDeferred);  // in order, behind 2
  EXPECT_TRUE(cache.Deferred(2) && cache.Deferred(3));
  // 0 done: kept 100 + 1 in flight 150 = 250; 2 starts after evicting 0 (never used again).
  std::vector<HostBlockCache::Started> s = cache.Complete(0, nullptr);
  ASSERT_EQ(s.size(), 1u);
  EXPECT_EQ(s[0].key, 2u);
  EXPECT_FALSE(s[0].hit);
  EXPECT_EQ(cache.stats().evictions, 1u);
  s = cache.Complete(1, nullptr);
  ASSERT_EQ(s.size(), 1u);
  EXPECT_EQ(s[0].key, 3u);
  cache.Complete(2, nullptr);
  cache.Complete(3, nullptr);
  EXPECT_EQ(cache.stats().deferred, 2u);
  EXPECT_LE(cache.stats().peak_bytes, 300u);
}

// The replay of the scheduler with random graphs, paths and budgets: the budget never exceeded,
// every load a hit or a miss, compulsory bytes at least, fewer reads with a larger cache.
TEST(HostBlockCache, ReplayOverTheScheduler) {
  for (std::uint32_t seed = 1; seed <= 20; ++seed) {
    std::mt19937 rng(seed);
    const std::vector<TravelVertex> vertices = testing::RandomVertices(12, 10, 4, rng);
    std::vector<std::uint64_t> sub(12), state(12, 8), mesh(10);
    for (auto& b : sub) b = 100 + rng() % 1000;
    for (auto& b : mesh) b = 100 + rng() % 1000;
    const TravelGraph graph = BuildGraph(vertices, sub, state, mesh);
    std::vector<HostBlockCost> costs;
    std::uint64_t compulsory = 0, largest_vertex = 0;
    for (std::uint32_t k = 0; k < graph.block_count(); ++k) {
      const std::uint64_t b = graph.BlockBytes(graph.BlockOfKey(k));
      const bool light = k < graph.light_block_count();
      costs.push_back({b, b, light ? b : 2 * b});
    }
    for (std::uint32_t v = 0; v < graph.vertex_count(); ++v) {
      BlockId blocks[2];
      const int n = graph.BlocksOf(v, blocks);
      std::uint64_t need = 0;
      for (int k = 0; k < n; ++k) need += costs[graph.BlockKey(blocks[k])].in_flight_bytes;
      largest_vertex = std::max(largest_vertex, need);
    }
    SchedulerOptions o;
    o.budget_bytes = BlockResidency::LargestVertexNeed(graph, 0) + 600;
    o.eviction = Eviction::kMin;
    const std::vector<std::uint32_t> path = SearchTravelPath(graph, Strategy::kNaive1, StrategyParams{});
    std::vector<bool> used(graph.block_count(), false);
    for (const BlockId& b : ScheduledLoads(graph, path, o)) used[graph.BlockKey(b)] = true;
    for (std::uint32_t k = 0; k < graph.block_count(); ++k) compulsory += used[k] ? costs[k].read_bytes : 0;
    std::uint64_t reads[3];
    const std::uint64_t budgets[3] = {largest_vertex, 3 * largest_vertex, 1000 * largest_vertex};
    for (int i = 0; i < 3; ++i) {
      HostBlockCache cache(costs, budgets[i], Eviction::kMin);
      ReplayHostCache(graph, path, o, cache, graph.light_block_count());
      const HostCacheStats& s = cache.stats();
      EXPECT_LE(s.peak_bytes, budgets[i]) << "seed " << seed;
      EXPECT_EQ(s.hits + s.misses, ScheduledLoads(graph, path, o).size());
      reads[i] = s.bytes_from_disk;
    }
    EXPECT_GE(reads[0], compulsory) << "seed " << seed;
    EXPECT_GE(reads[0], reads[1]) << "seed " << seed;
    EXPECT_GE(reads[1], reads[2]) << "seed " << seed;
    EXPECT_EQ(reads[2], compulsory) << "seed " << seed << ": a cache that holds everything reads once";
  }
}

}  // namespace
}  // namespace ooc::shade
