// The shard partition (shard.h) on hand-made submatrices: every submatrix in one shard, the
// predicted times balanced, blocks kept together where that costs no balance, the same answer
// every time, and the I/N and run forms.
#include <gtest/gtest.h>

#include <algorithm>
#include <numeric>

#include "ooc/format/error.h"
#include "ooc/shade/render/shard.h"

namespace ooc::shade {
namespace {

// `n` submatrices with `lightcuts` invocations each, over light blocks of `per_block` submatrices.
std::vector<SubmatrixWork> Uniform(std::uint32_t n, std::uint64_t lightcuts, std::uint32_t per_block) {
  std::vector<SubmatrixWork> w(n);
  for (std::uint32_t i = 0; i < n; ++i) {
    w[i].lightcuts = lightcuts;
    w[i].light_block = i / per_block;
  }
  return w;
}

std::vector<std::uint32_t> ShardOf(const std::vector<ShardLoad>& shards, std::size_t submatrices) {
  std::vector<std::uint32_t> of(submatrices, ~0u);
  for (std::uint32_t k = 0; k < shards.size(); ++k)
    for (std::uint32_t i : shards[k].submatrices) {
      EXPECT_EQ(of[i], ~0u) << "submatrix " << i << " in two shards";
      of[i] = k;
    }
  for (std::size_t i = 0; i < submatrices; ++i) EXPECT_NE(of[i], ~0u) << "submatrix " << i << " in none";
  return of;
}

TEST(ShardPartition, EverySubmatrixOnceAndTheTimesBalance) {
  std::vector<SubmatrixWork> work;
  for (std::uint32_t i = 0; i < 60; ++i) {
    SubmatrixWork w;
    w.lightcuts = 1000 + 37 * ((i * 7919) % 101);  // uneven costs
    w.visibility = 20000 + 500 * (i % 13);
    w.integrate = 1000;
    w.light_block = i % 6;
    w.mesh_blocks = {i % 4, (i + 1) % 4};
    work.push_back(w);
  }
  const std::vector<std::uint64_t> light(6, 1 << 16), mesh(4, 1 << 14);
  const ShardCostModel model;
  for (std::uint32_t n : {1u, 2u, 3u, 7u}) {
    const std::vector<ShardLoad> shards = PartitionShards(work, light, mesh, n, model);
    ASSERT_EQ(shards.size(), n);
    ShardOf(shards, work.size());
    double total = 0, slowest = 0, largest_one = 0;
    for (const auto& w : work) largest_one = std::max(largest_one, KernelSeconds(w, model));
    for (const ShardLoad& s : shards) {
      EXPECT_TRUE(std::is_sorted(s.submatrices.begin(), s.submatrices.end()));
      total += s.kernel_s + s.read_s;
      slowest = std::max(slowest, s.kernel_s + s.read_s);
    }
    // Greedy longest-first: the slowest shard is within one submatrix (and its blocks) of the mean.
    const double blocks_s = (6.0 * (1 << 16) + 4.0 * (1 << 14)) / model.read_bytes_per_s;
    EXPECT_LE(slowest, total / n + largest_one + blocks_s) << n << " shards";
  }
}

TEST(ShardPartition, SubmatricesOfOneBlockStayTogetherWhenThatCostsNoBalance) {
  // Four light blocks of four equal submatrices each, the blocks' reads as costly as a
  // submatrix's kernels: two shards take two whole blocks each, reading each block once.
  const std::vector<SubmatrixWork> work = Uniform(16, 10000, 4);
  ShardCostModel model;
  const std::uint64_t bytes = std::uint64_t(KernelSeconds(work[0], model) * model.read_bytes_per_s);
  const std::vector<std::uint64_t> light(4, bytes);
  const std::vector<ShardLoad> shards = PartitionShards(work, light, {}, 2, model);
  const std::vector<std::uint32_t> of = ShardOf(shards, work.size());
  for (std::uint32_t i = 0; i < 16; ++i) EXPECT_EQ(of[i], of[i / 4 * 4]) << "submatrix " << i;
  EXPECT_EQ(shards[0].read_bytes, 2 * bytes);
  EXPECT_EQ(shards[1].read_bytes, 2 * bytes);
  EXPECT_EQ(shards[0].submatrices.size(), 8u);
}

TEST(ShardPartition, SameAnswerEveryTimeAndEmptyShardsBeyondTheSubmatrices) {
  const std::vector<SubmatrixWork> work = Uniform(5, 12345, 2);
  const std::vector<std::uint64_t> light(3, 4096);
  const ShardCostModel model;
  const auto a = PartitionShards(work, light, {}, 8, model);
  const auto b = PartitionShards(work, light, {}, 8, model);
  ASSERT_EQ(a.size(), 8u);
  std::size_t empty = 0;
  for (std::size_t k = 0; k < a.size(); ++k) {
    EXPECT_EQ(a[k].submatrices, b[k].submatrices);
    empty += a[k].submatrices.empty();
    if (a[k].submatrices.empty()) {
      EXPECT_EQ(a[k].read_bytes, 0u);
      EXPECT_EQ(a[k].predicted_s(model), model.fixed_s);
    }
  }
  EXPECT_EQ(empty, 3u);
  ShardOf(a, work.size());
}

TEST(ShardPartition, PlanPredictsTheSpeedUpFromTheSlowestShard) {
  const std::vector<SubmatrixWork> work = Uniform(8, 100000, 1);
  const std::vector<std::uint64_t> light(8, 0);
  ShardCostModel model;
  model.fixed_s = 0;
  const std::uint32_t counts[] = {1, 2, 4, 8, 16};
  const nlohmann::json plan = ShardPlanJson(work, light, {}, counts, model);
  ASSERT_EQ(plan["counts"].size(), 5u);
  for (std::size_t k = 0; k < 4; ++k) {
    EXPECT_NEAR(plan["counts"][k]["speedup"].get<double>(), double(counts[k]), 1e-9) << counts[k];
    EXPECT_NEAR(plan["counts"][k]["balance"].get<double>(), 1.0, 1e-9);
  }
  EXPECT_NEAR(plan["counts"][4]["speedup"].get<double>(), 8.0, 1e-9) << "8 submatrices: no more than 8x";
}

TEST(ShardSpecs, ParseShardTakesIOverNOnly) {
  EXPECT_EQ(ParseShard("2/3", "--shard"), (ShardSpec{2, 3}));
  EXPECT_EQ(ParseShard("1/1", "--shard"), (ShardSpec{1, 1}));
  for (const char* bad : {"", "3", "0/3", "4/3", "1/0", "-1/3", "1/3/4", " 1/3", "1/1025", "a/b", "1/3x"}) {
    try {
      ParseShard(bad, "--shard");
      ADD_FAILURE() << bad;
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), ExitCode::kBadArguments) << bad;
      EXPECT_NE(std::string(e.what()).find("--shard"), std::string::npos) << e.what();
    }
  }
}

TEST(ShardSpecs, RunsRoundTripAndRefuseDisorder) {
  const std::vector<std::uint32_t> ids = {0, 1, 2, 5, 7, 8};
  const nlohmann::json runs = ToRuns(ids);
  EXPECT_EQ(runs, nlohmann::json::parse("[[0,2],[5,5],[7,8]]"));
  EXPECT_EQ(FromRuns(runs, 9, "x"), ids);
  EXPECT_TRUE(FromRuns(nlohmann::json::array(), 9, "x").empty());
  for (const char* bad : {"[[0,2],[2,3]]", "[[3,1]]", "[[0,9]]", "[[0]]", "{}", "[[-1,2]]", "[[\"0\",1]]"})
    EXPECT_THROW(FromRuns(nlohmann::json::parse(bad), 9, "x"), Error) << bad;
}

}  // namespace
}  // namespace ooc::shade
