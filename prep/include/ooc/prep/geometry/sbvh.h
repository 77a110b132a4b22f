// CONSTRUCTSBVH (Algorithm 1 of the paper, line 4): the per-chunk SBVH with spatial splits
// [Stich et al. 2009], built by Embree's rtcBuildBVH (RTC_BUILD_QUALITY_HIGH with a
// splitPrimitive callback) and written straight into the format's BvhNode layout.
#pragma once

#include <embree3/rtcore.h>

#include <cstdint>
#include <span>

#include "ooc/format/chunks.h"
#include "ooc/format/layout.h"

namespace ooc::prep {

// Largest leaf (triangle references per leaf slot) the builder makes.
inline constexpr std::uint32_t kSbvhMaxLeafSize = 8;
// Deepest node the builder makes (the root has depth 1): a traversal stack of this many
// entries never overflows. Embree turns the last levels into leaves before this depth.
inline constexpr std::uint32_t kSbvhMaxDepth = 48;
// Spatial splits may add up to this many references per triangle, in total (Embree's
// primitiveArrayCapacity is kSbvhSplitFactor × the triangle count).
inline constexpr std::uint32_t kSbvhSplitFactor = 2;

// ConstructSbvh anchors a chunk's build to `split_reference` (sbvh.cpp) only where the
// reference's surface area exceeds the chunk's by this factor.
inline constexpr double kSbvhAnchorMinAreaRatio = 2.0;

// Embree's spatial-split threshold (SPATIAL_ASPLIT_AREA_THRESHOLD of Embree 3): a node's
// spatial splits are searched only where its object split's children overlap by at least this
// fraction of the root's surface area.
inline constexpr double kEmbreeSpatialSplitAreaThreshold = 5e-6;
// Small inputs: with the scene's box as the root, a scene of n triangles has spatial splits
// searched in nodes down to about 5e-6 · n triangles' share of its area (5 triangles for
// Embree's build of a 1 M-triangle scene, a third of one for a 69 k-triangle one: every node
// down to the leaves, ~80 splitter calls per triangle, 80 % of the build). ConstructSbvh
// enlarges the reference of a chunk of at least kSbvhSmallInputMinTriangles triangles to
// (chunk area) · kSbvhSpatialSplitMinNodeTriangles / (5e-6 · triangles), so that nodes of
// fewer triangles' worth of area are not searched (docs/bench-prep.md).
inline constexpr double kSbvhSpatialSplitMinNodeTriangles = 4.0;
inline constexpr std::uint32_t kSbvhSmallInputMinTriangles = 4096;

// Builds the SBVH of one geometry chunk. The result:
//  - triangles: the input triangles, reordered so that they appear in the order leaves
//    first reference them (depth-first, left to right): leaves read nearby memory;
//  - refs: per leaf, the indices into `triangles` of its references (unique within a leaf;
//    a spatially split triangle appears in several leaves);
//  - nodes: node 0 is the root; each slot's box bounds the part of its subtree's triangles
//    that lies inside it (spatial splits clip the triangle polygon exactly, the box is rounded
//    outward to float). A chunk whose root is one leaf has one node with slot 1 empty.
//    Empty slots have child = kInvalidIndex, count = 0 and an inverted box (lo > hi);
//  - bounds: the bounds of all triangle vertices.
// `split_reference` (the scene's box; empty: the chunk's own) is the box whose surface area
// Embree's spatial-split threshold is relative to, as in Embree's own build of the whole
// scene: spatial splits are tried where the child boxes of the best object split overlap by
// at least 5e-6 of its area; a chunk of many small triangles gets a larger reference
// (kSbvhSpatialSplitMinNodeTriangles). It changes which splits are tried, not the result's
// validity.
// An empty span gives one node with two empty slots. Preconditions: every vertex finite
// (else Error kBadInput naming the triangle's prim_id), at most 2^31 triangles. Embree
// failures become ooc::Error (out of memory → kResourceLimit).
GeometryChunk ConstructSbvh(RTCDevice device, std::span<const layout::Triangle> triangles,
                            const Bounds3& split_reference = Bounds3{});

// The exact split of the part of `triangle` inside `box` by the plane x[axis] = position:
// left/right receive the (outward-rounded float) bounds of the polygon pieces on either side,
// intersected with `box`; a side with no piece gets an inverted (empty) box. This is the
// splitPrimitive callback of ConstructSbvh, exposed for tests.
void SplitTriangleBox(const layout::Triangle& triangle, const Bounds3& box, int axis, float position,
                      Bounds3& left, Bounds3& right);

}  // namespace ooc::prep
