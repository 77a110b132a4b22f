// CONSTRUCTHIGHLEVELHLBVH (Algorithm 1 of the paper, line 9): the top-level HLBVH over the geometry
// chunks' bounding boxes [Pantaleoni and Luebke 2010].
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "ooc/format/chunks.h"
#include "ooc/format/layout.h"

namespace ooc::prep {

// Morton bits (of 63) that define an HLBVH cluster: chunks whose centroid codes share these
// top bits form one cluster, built as an LBVH on the remaining bits; an SAH build then joins
// the clusters (the "SAH over the top levels" of [Pantaleoni and Luebke 2010]).
inline constexpr int kHlbvhClusterBits = 15;

// Builds the binary HLBVH whose leaves are chunks: every slot with count == 1 names one chunk
// index (child), every chunk appears in exactly one slot, node 0 is the root, and each slot's
// box is the union of its subtree's chunk boxes (a leaf slot's box is the chunk's box). One
// chunk gives one node with slot 1 empty; no chunks give one node with both slots empty
// (empty slots: child kInvalidIndex, count 0, inverted box). Deterministic. Safe on any
// boxes (empty or non-finite ones sort to an arbitrary place but never break the tree);
// throws Error(kResourceLimit) for 2^32 chunks or more.
std::vector<layout::BvhNode> ConstructHighLevelHlbvh(std::span<const Bounds3> chunk_bounds);

}  // namespace ooc::prep
