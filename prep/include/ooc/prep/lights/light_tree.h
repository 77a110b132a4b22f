// The VPL light trees of Algorithm 1 of the paper (lines 13 and 18): CONSTRUCTKDTREE over one VPL
// chunk and CONSTRUCTHIGHLEVELKDTREE over the chunks' roots, both in the SoA layout of
// layout::LightTreeHeader / ooc::LightTree (the light tree of [Walter et al. 2006], as the paper stores it).
//
// Node numbering (both trees): internal nodes in pre-order, node 0 is the root whenever there
// is an internal node; the left child's subtree comes before the right child's. node_index
// holds {parent internal node (kInvalidIndex at the root), first leaf} per node, leaves first.
//
// Normal cones (node_cone: axis xyz, cos half-angle): cos >= -1 is a real cone that contains
// the normal of every kCosine VPL below the node (merged pairwise as in [Walter 2005], padded
// by kConePadding radians against rounding). Non-cosine VPLs (see vpl.h) and cones that cover
// the sphere give cos < -1, with two values the shade side may rely on:
//   kConeAllDirections (-2)  any direction; only kCosine and kIsotropic VPLs below.
//   kConeRefine        (-3)  a kSpot or kDirectional VPL is below: the cluster has no valid
//                            error bound, refine it (never a cut representative).
// The axis of a cos < -1 cone is (0, 0, 1).
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "ooc/format/chunks.h"
#include "ooc/prep/lights/vpl.h"

namespace ooc::prep {

inline constexpr float kConeAllDirections = -2.0f;
inline constexpr float kConeRefine = -3.0f;
inline constexpr float kConePadding = 1e-5f;  // radians added to every merged cone

// LightTree::flags bit: the tree is a top-level tree over VPL chunks (CONSTRUCTHIGHLEVELKDTREE).
// Its leaf k is chunk k: a child reference kLightLeafBit | k names chunk index k, whose own
// root holds the authoritative energy, cone and bounds. The top-level tree keeps the chunks in
// their (Morton) stream order, so the chunks below node j are the contiguous index range
// [first_leaf, first_leaf + node_leaf_count) and every array has the ordinary chunk-tree shape
// (N leaves, N - 1 internal nodes, node_index for both), which the format's validator checks.
// The leaf arrays are only a digest of each chunk, not VPLs: leaf_energy = the chunk's energy,
// leaf_position = the centre of its bounds, leaf_normal = its cone axis when the cone is a
// real one (cos >= -1), else 0 0 0; it has no leaf_bounce. A top-level tree over one chunk has
// no internal node: root = kLightLeafBit | 0.
inline constexpr std::uint32_t kLightTreeTopLevel = 1u;

// The summary of a chunk's tree kept in memory after CREATEANDSTREAMOUTCHUNK: its root.
struct LightChunkSummary {
  float energy[3] = {0, 0, 0};
  float cone[4] = {0, 0, 1, kConeAllDirections};
  Bounds3 bounds;
  std::uint64_t vpls = 0;
};

// The root summary of a chunk tree (its root node, or its single leaf). Precondition: `tree`
// came from ConstructKdTree (or a validating decoder) and is not empty.
LightChunkSummary SummarizeLightTree(const LightTree& tree);

// CONSTRUCTKDTREE: a binary kd-tree over one chunk of VPLs. Each node splits its VPLs at the
// median along the longest axis of their positions' bounding box (ties broken by input index,
// so the result is deterministic; a median split by count also separates coincident
// positions, so depth <= ceil(log2 N) + 1). Internal nodes get the summed energy (summed in
// double precision over the node's leaves, then rounded once), the merged normal cone, the
// bounds of the leaf positions, both children and the leaf count. Leaves are stored in tree
// order (the VPLs below a node are contiguous). One VPL gives a tree without internal nodes
// whose root is kLightLeafBit | 0; no VPL gives an empty tree (root kInvalidIndex).
// Throws Error(kBadInput) naming the VPL index for a non-finite position, normal or energy or a
// negative energy, and Error(kResourceLimit) for more than 2^31 - 1 VPLs. Safe on any input.
LightTree ConstructKdTree(std::span<const Vpl> vpls);
// The same, with each VPL's light-path bounce (bounces[i] for vpls[i]; 0 = direct light): the
// tree's leaf_bounce holds them in leaf order, for the direct / indirect AOV split of
// ooc-shade. The tree's shape does not depend on the bounces. Throws Error(kBadArguments)
// when bounces is not empty and its size differs from vpls'; empty bounces = the overload above.
LightTree ConstructKdTree(std::span<const Vpl> vpls, std::span<const std::uint32_t> bounces);

// CONSTRUCTHIGHLEVELKDTREE over the chunk roots, in chunk-index (stream) order: nodes split the
// chunk sequence at its middle, which keeps every node's chunks contiguous (the sequence is
// Morton-ordered, so contiguous halves are spatially coherent). Internal nodes as in
// ConstructKdTree, merged from the chunk summaries; leaves and flags as kLightTreeTopLevel
// says. No chunk gives an empty tree (flags still kLightTreeTopLevel); throws
// Error(kResourceLimit) for more than 2^31 - 1 chunks and Error(kBadInput) for a summary with
// non-finite or negative values or empty bounds.
LightTree ConstructHighLevelKdTree(std::span<const LightChunkSummary> chunks);

}  // namespace ooc::prep
