// The sample windows' boundaries (sample_windows.h): on the nested ranges a sample tree's
// submatrices have, no window boundary splits a submatrix when every submatrix holds at most half
// a window; every window holds at most the capacity and, but for the last, at least half of it;
// where a submatrix is larger than that, the fewest are split.
#include "ooc/shade/core/sample_windows.h"

#include <gtest/gtest.h>

#include <random>
#include <vector>

namespace ooc::shade {
namespace {

// A random binary sample tree over [first, first + count): every node with more than `leaf`
// samples splits at a random point; each node is a submatrix range with probability 1/2 (a
// leaf always), as PARTITIONMATRIX outputs some nodes and splits the others.
void Tree(std::uint32_t first, std::uint32_t count, std::uint32_t leaf, std::mt19937& rng,
          std::vector<SampleRange>& out) {
  if (count <= leaf) {
    out.push_back({first, count});
    return;
  }
  if (rng() % 2) out.push_back({first, count});
  const std::uint32_t left = 1 + rng() % (count - 1);
  Tree(first, left, leaf, rng, out);
  Tree(first + left, count - left, leaf, rng, out);
}

void ExpectWindowsWellFormed(const std::vector<std::uint32_t>& ends, std::uint32_t samples,
                             std::uint64_t capacity) {
  ASSERT_FALSE(ends.empty());
  EXPECT_EQ(ends.back(), samples);
  std::uint32_t start = 0;
  for (std::size_t k = 0; k < ends.size(); ++k) {
    ASSERT_GT(ends[k], start);
    EXPECT_LE(ends[k] - start, capacity) << "window " << k;
    if (k + 1 < ends.size()) {
      EXPECT_GE(ends[k] - start, capacity / 2) << "window " << k;
    }
    start = ends[k];
  }
}

TEST(SampleWindows, NoBoundarySplitsASubmatrixOfAtMostHalfAWindow) {
  for (std::uint32_t seed = 1; seed <= 20; ++seed) {
    std::mt19937 rng(seed);
    const std::uint32_t samples = 5000 + rng() % 50000;
    const std::uint64_t capacity = 2000 + rng() % 3000;
    // Only ranges of at most capacity / 2 (the tree's larger nodes are not submatrices here).
    std::vector<SampleRange> all, ranges;
    Tree(0, samples, 64, rng, all);
    for (const SampleRange& r : all)
      if (r.count <= capacity / 2) ranges.push_back(r);
    const std::vector<std::uint32_t> ends = WindowEnds(ranges, samples, capacity);
    ExpectWindowsWellFormed(ends, samples, capacity);
    EXPECT_EQ(SplitRanges(ranges, ends), 0u) << "seed " << seed;
    // Fixed-size windows, what the render had before, do split them.
    std::vector<std::uint32_t> fixed;
    for (std::uint64_t e = capacity; e < samples; e += capacity) fixed.push_back(std::uint32_t(e));
    fixed.push_back(samples);
    EXPECT_GT(SplitRanges(ranges, fixed), 0u) << "seed " << seed;
  }
}

TEST(SampleWindows, LargerSubmatricesAreSplitAsLittleAsTheCapacityAllows) {
  // One submatrix over everything and two halves: no boundary avoids the whole one, each
  // boundary can avoid the halves' insides only at their meeting point.
  const std::vector<SampleRange> ranges = {{0, 1000}, {0, 600}, {600, 400}};
  const std::vector<std::uint32_t> ends = WindowEnds(ranges, 1000, 700);
  ExpectWindowsWellFormed(ends, 1000, 700);
  EXPECT_EQ(ends, (std::vector<std::uint32_t>{600, 1000}));
  EXPECT_EQ(SplitRanges(ranges, ends), 1u);
  // Everything in one window; no view at all.
  EXPECT_EQ(WindowEnds(ranges, 1000, 1000), (std::vector<std::uint32_t>{1000}));
  EXPECT_TRUE(WindowEnds(ranges, 0, 10).empty());
  // Capacity 1: every sample its own window.
  EXPECT_EQ(WindowEnds({}, 3, 1), (std::vector<std::uint32_t>{1, 2, 3}));
}

}  // namespace
}  // namespace ooc::shade
