// CLUSTERSURFACESSAMPLES (Algorithm 1 of the paper, line 20): the surface samples of a view
// clustered into a binary hierarchy, the "sample tree" that PARTITIONMATRIX traverses
// simultaneously with the light tree (Algorithm 2 of the paper).
#pragma once

#include <cstdint>
#include <vector>

#include "ooc/format/chunks.h"
#include "ooc/format/layout.h"

namespace ooc::prep {

// One node of the sample tree. Samples are stored in tree order, so a node's samples are the
// contiguous range [first, first + count) of the reordered sample array.
struct SampleNode {
  Bounds3 bounds;                 // bounds of the sample positions
  float cone[4] = {0, 0, 1, -2};  // normal cone: unit axis xyz, cos(half angle); cos < -1: "all"
  std::uint32_t first = 0;
  std::uint32_t count = 0;
  std::uint32_t child[2] = {layout::kInvalidIndex, layout::kInvalidIndex};  // both invalid: leaf
  bool IsLeaf() const { return child[0] == layout::kInvalidIndex; }
};

struct SampleTree {
  std::vector<SampleNode> nodes;  // node 0 is the root; empty when there are no samples
  std::uint32_t max_leaf_samples = 0;
  bool empty() const { return nodes.empty(); }
};

inline constexpr std::uint32_t kDefaultMaxLeafSamples = 8;

// CLUSTERSURFACESSAMPLES: reorders `samples` into tree order and builds a binary tree over them.
// Each node with more than max_leaf_samples samples splits at the median sample along the
// longest axis of its position bounds (std::nth_element; the two halves differ by at most one
// sample), so the tree is balanced, its depth is ceil(log2(n / max_leaf_samples)) and every
// leaf holds 1..max_leaf_samples samples. Coincident samples (zero extent) are split by count
// all the same, which keeps leaves small whatever the input; zero samples give an empty tree and
// one sample a single leaf. Internal nodes have exactly two children; child indices are always
// greater than the parent's.
// Preconditions: max_leaf_samples >= 1 and samples.size() < 2^32. Positions and normals come
// from primary visibility; a non-finite position throws Error(kBadInput) naming the sample, so
// the function is safe on untrusted samples. `companion`, when given, holds one value per
// sample (the samples' texture colours) and is reordered with them; the samples' order and
// the tree are the same with or without it (the companion costs a 52-byte copy per sample).
SampleTree ClusterSurfaceSamples(std::vector<layout::SurfaceSample>& samples,
                                 std::uint32_t max_leaf_samples = kDefaultMaxLeafSamples,
                                 std::vector<std::uint32_t>* companion = nullptr);

}  // namespace ooc::prep
