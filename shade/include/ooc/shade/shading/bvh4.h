// A geometry chunk's binary SBVH collapsed into a 4-wide BVH for VISIBILITYTEST (Bvh4Node,
// shade/shaders/common/visibility_layout.glsl), on the host when a mesh block is prepared: the
// archive keeps its BVH2, and the device holds no more bytes than the travel graph accounts for
// a block (MeshBlockDeviceBytes).
#ifndef OOC_SHADE_SHADING_BVH4_H
#define OOC_SHADE_SHADING_BVH4_H

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "ooc/format/layout.h"
#include "visibility_layout.glsl"

namespace ooc::shade {

// Collapses `nodes` (layout::BvhNode, node 0 the root, every internal child index greater than
// its parent's, as DecodeGeometryChunk guarantees) into Bvh4Nodes, node 0 the root, every
// internal child index greater than its parent's. Each 4-wide node replaces a connected group of
// one to three binary nodes (so at most four outward slots); its child slots are the group's
// outward slots, with their boxes and leaf ranges exactly as the binary nodes hold them, in
// left-to-right order, so both BVHs reach the same leaves through the same boxes and a segment
// is occluded in one iff it is in the other. The groups are the cheapest ones by the surface
// area heuristic (a dynamic program over the tree: the sum, over the 4-wide nodes, of their
// boxes' areas, which a random ray's visit count is proportional to).
//
// Bounds the renderer relies on: at most ceil(N / 2) nodes for N binary nodes, so the 128-B
// nodes take at most 64 (N + 1) bytes, within the payload's 64 N bytes of binary nodes plus its
// 192 bytes of header padding (MeshBlockDeviceBytes stays exact as it was); and a traversal
// needs at most two stack entries per binary level, so kBvh4StackSize = 2 kBvhStackSize holds
// what the binary stack holds. Where the cheapest grouping would break either (rare), the
// groups are taken bottom-up instead (a deepest node's parent with its internal children, every
// group but the root's of two or three nodes), which keeps both by construction.
//
// Throws Error(kBadInput) with `where` when a binary node is the child of two slots (a valid
// SBVH is a tree). Binary nodes that no slot reaches are left out.
// How the binary nodes are grouped: kSah as above (falling back to kBottomUp where it would break
// a bound), or kBottomUp only (for the tests of that path).
enum class Bvh4Grouping { kSah, kBottomUp };
std::vector<layout::Bvh4Node> CollapseToBvh4(std::span<const layout::BvhNode> nodes, const std::string& where,
                                             Bvh4Grouping grouping = Bvh4Grouping::kSah);

// The deepest stack a traversal of `nodes` can need: the most entries pending along any path
// from the root (a node with c internal children pushes c - 1 of them).
std::uint32_t Bvh4StackNeed(std::span<const layout::Bvh4Node> nodes);

}  // namespace ooc::shade

#endif  // OOC_SHADE_SHADING_BVH4_H
