// Tests of CLUSTERSURFACESSAMPLES (sample_tree.h).
#include "ooc/prep/view/sample_tree.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "ooc/format/error.h"

namespace ooc::prep {
namespace {

std::vector<layout::SurfaceSample> RandomSamples(std::uint32_t n, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1, 1);
  std::vector<layout::SurfaceSample> samples(n);
  for (std::uint32_t i = 0; i < n; ++i) {
    auto& s = samples[i];
    for (int k = 0; k < 3; ++k) s.position[k] = u(rng) * (k == 0 ? 10.0f : 1.0f);
    float nrm[3] = {u(rng), u(rng), 1.0f};
    const float len = std::sqrt(nrm[0] * nrm[0] + nrm[1] * nrm[1] + nrm[2] * nrm[2]);
    for (int k = 0; k < 3; ++k) s.normal[k] = nrm[k] / len;
    s.pixel = i;
    s.weight = 1;
  }
  return samples;
}

// Checks every structural invariant of the tree over `samples` (already reordered).
void ExpectValidTree(const SampleTree& tree, const std::vector<layout::SurfaceSample>& samples,
                     std::uint32_t max_leaf) {
  ASSERT_FALSE(tree.empty());
  EXPECT_EQ(tree.nodes[0].first, 0u);
  EXPECT_EQ(tree.nodes[0].count, samples.size());
  std::vector<int> leaf_cover(samples.size(), 0);
  for (std::size_t i = 0; i < tree.nodes.size(); ++i) {
    const SampleNode& node = tree.nodes[i];
    ASSERT_GE(node.count, 1u);
    for (std::uint32_t s = node.first; s < node.first + node.count; ++s) {
      for (int k = 0; k < 3; ++k) {
        EXPECT_LE(node.bounds.lo[k], samples[s].position[k]);
        EXPECT_GE(node.bounds.hi[k], samples[s].position[k]);
      }
      if (node.cone[3] >= -1) {
        const float* n = samples[s].normal;
        const float dot = node.cone[0] * n[0] + node.cone[1] * n[1] + node.cone[2] * n[2];
        EXPECT_GE(dot, node.cone[3]) << "normal outside the cone of node " << i;
      }
    }
    if (node.IsLeaf()) {
      EXPECT_LE(node.count, max_leaf);
      EXPECT_EQ(node.child[1], layout::kInvalidIndex);
      for (std::uint32_t s = node.first; s < node.first + node.count; ++s) ++leaf_cover[s];
    } else {
      ASSERT_GT(node.child[0], i);
      ASSERT_LT(node.child[1], tree.nodes.size());
      const SampleNode& a = tree.nodes[node.child[0]];
      const SampleNode& b = tree.nodes[node.child[1]];
      EXPECT_EQ(a.first, node.first);
      EXPECT_EQ(b.first, a.first + a.count);
      EXPECT_EQ(a.count + b.count, node.count);
      EXPECT_LE(std::max(a.count, b.count) - std::min(a.count, b.count), 1u);  // median split
    }
  }
  for (int c : leaf_cover) EXPECT_EQ(c, 1);
}

TEST(SampleTree, RandomSamplesFormAValidBalancedTree) {
  auto samples = RandomSamples(1000, 7);
  const auto tree = ClusterSurfaceSamples(samples, 8);
  ExpectValidTree(tree, samples, 8);
  // Reordering is a permutation: every pixel is still there exactly once.
  std::vector<std::uint32_t> pixels;
  for (const auto& s : samples) pixels.push_back(s.pixel);
  std::sort(pixels.begin(), pixels.end());
  for (std::uint32_t i = 0; i < pixels.size(); ++i) ASSERT_EQ(pixels[i], i);
  // The root splits the longest axis (x spans 20, y and z span 2).
  const auto& left = tree.nodes[tree.nodes[0].child[0]];
  const auto& right = tree.nodes[tree.nodes[0].child[1]];
  EXPECT_LE(left.bounds.hi[0], right.bounds.lo[0]);
  // Leaves are spatially coherent: much smaller than the root along x.
  EXPECT_LT(left.bounds.hi[0] - left.bounds.lo[0], 11.0f);
}

TEST(SampleTree, CoincidentSamplesStillSplitIntoSmallLeaves) {
  std::vector<layout::SurfaceSample> samples(777);
  for (std::uint32_t i = 0; i < samples.size(); ++i) {
    samples[i].position[0] = 1, samples[i].position[1] = 2, samples[i].position[2] = 3;
    samples[i].normal[2] = 1;
    samples[i].pixel = i % 100;
  }
  const auto tree = ClusterSurfaceSamples(samples, 4);
  ExpectValidTree(tree, samples, 4);
  EXPECT_GT(tree.nodes.size(), 300u);
  EXPECT_GT(tree.nodes[0].cone[3], 0.99f);
}

TEST(SampleTree, SingleAndZeroSamples) {
  std::vector<layout::SurfaceSample> none;
  EXPECT_TRUE(ClusterSurfaceSamples(none).empty());
  auto one = RandomSamples(1, 3);
  const auto tree = ClusterSurfaceSamples(one, 1);
  ASSERT_EQ(tree.nodes.size(), 1u);
  EXPECT_TRUE(tree.nodes[0].IsLeaf());
  EXPECT_EQ(tree.nodes[0].bounds.lo[0], one[0].position[0]);
  EXPECT_EQ(tree.nodes[0].bounds.hi[0], one[0].position[0]);
}

TEST(SampleTree, OppositeNormalsGiveAnAllDirectionsCone) {
  auto samples = RandomSamples(2, 5);
  for (int k = 0; k < 3; ++k) samples[0].normal[k] = 0, samples[1].normal[k] = 0;
  samples[0].normal[1] = 1;
  samples[1].normal[1] = -1;
  const auto tree = ClusterSurfaceSamples(samples, 2);
  EXPECT_LT(tree.nodes[0].cone[3], -1.0f);
}

TEST(SampleTree, NonFinitePositionIsBadInput) {
  auto samples = RandomSamples(10, 9);
  samples[4].position[1] = std::numeric_limits<float>::quiet_NaN();
  try {
    ClusterSurfaceSamples(samples);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadInput);
    EXPECT_NE(std::string(e.what()).find("sample 4"), std::string::npos);
  }
}

}  // namespace
}  // namespace ooc::prep
