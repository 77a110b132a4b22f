// VISIBILITYTEST's buffer and push-constant layouts, shared by C++ and GLSL (the pattern of
// ooc/format/layout.h: 32-bit scalars and arrays of them only, so std430 and C++ agree).
// C++ includes it as "visibility_layout.glsl" (shade/shaders/common is on the tests' include path).
#ifndef OOC_SHADE_VISIBILITY_LAYOUT_GLSL
#define OOC_SHADE_VISIBILITY_LAYOUT_GLSL

#ifdef __cplusplus
#include <cstddef>
#include <cstdint>
namespace ooc::layout {
using uint = std::uint32_t;
#define OOC_VIS_CONST(type, name, value) inline constexpr type name = value;
#else
#define OOC_VIS_CONST(type, name, value) const type name = value;
#endif

// A shadow-ray segment (48 B) from a surface point toward a light. The kernel offsets each end
// off its surface along its normal (Wächter & Binder, Ray Tracing Gems ch. 6), flipping the
// normal toward the other end; a zero normal means "not on a surface" (no offset: point
// lights, camera, tests). Hits are searched in t in [0, 1 - end_epsilon] of the offset segment.
struct ShadowSegment {
  float origin[3];
  float end[3];
  float origin_normal[3];
  float end_normal[3];
};

// Push constants of visibility.comp (32 B).
struct VisibilityParams {
  uint segment_count;
  uint node_count;        // nodes of the chunk; 0 = empty chunk, nothing is tested
  uint node_base;         // first node / ref / triangle of the chunk in the bound arrays, so one
  uint ref_base;          // mesh block buffer can hold several chunks; child and ref indices
  uint triangle_base;     // inside the chunk stay chunk-relative
  uint group_count;       // WorkgroupGrid::group_count
  uint group_multiplier;  // WorkgroupGrid::multiplier
  float end_epsilon;      // relative shortening at the light end (kShadowEndEpsilon)
};

// Occlusion flags (one uint per segment, OR-accumulated over chunks and blocks).
OOC_VIS_CONST(uint, kOccluded, 1u)
// Set together with kOccluded when the traversal could not finish: the BVH was deeper than the
// stack (builders keep depth <= kBvhStackSize), had a cycle, or an index out of its array.
// The answer is then conservative (occluded) and the host should report it.
OOC_VIS_CONST(uint, kOcclusionTraversalFailed, 2u)
OOC_VIS_CONST(uint, kBvhStackSize, 64u)

// A 4-wide BVH node (128 B, 8 texels of 16 B), collapsed on the host from a chunk's binary SBVH
// when its mesh block is prepared (CollapseToBvh4, ooc/shade/shading/bvh4.h), so the archive
// keeps its BVH2. Structure of arrays over the four child slots, so one vec4 operation tests one
// slab of all four boxes: lo_x[k] is slot k's box's lower x, and so on. Slot k as in BvhNode:
// count[k] == 0: child[k] is an internal node index (kInvalidIndex for an empty slot, whose box
// is all zero); count[k] > 0: a leaf over refs [child[k], child[k] + count[k]).
struct Bvh4Node {
  float lo_x[4];
  float hi_x[4];
  float lo_y[4];
  float hi_y[4];
  float lo_z[4];
  float hi_z[4];
  uint child[4];
  uint count[4];
};
// The traversal stack of the 4-wide BVH. A collapsed node pushes at most two entries per level
// of the binary BVH it replaces (CollapseToBvh4), so twice the binary stack always suffices.
OOC_VIS_CONST(uint, kBvh4StackSize, 2u * kBvhStackSize)
// The width of the BVH VISIBILITYTEST traverses in the shading kernels: 2 (the archive's
// BvhNode as it is) or 4 (Bvh4Node, collapsed at upload). A layout choice per device kind; the
// default is what measured fastest on lavapipe (docs/bench-shade.md).
OOC_VIS_CONST(uint, kBvhWidth, 4u)
OOC_VIS_CONST(uint, kVisibilityLocalSize, 64u)
// Default relative shortening at the light end: hits within 1e-4 of the segment's length from
// the light are ignored (the light's own surface, when no end normal is given).
OOC_VIS_CONST(float, kShadowEndEpsilon, 1e-4f)

#undef OOC_VIS_CONST
#ifdef __cplusplus
static_assert(sizeof(ShadowSegment) == 48 && offsetof(ShadowSegment, end) == 12 &&
              offsetof(ShadowSegment, origin_normal) == 24 && offsetof(ShadowSegment, end_normal) == 36);
static_assert(sizeof(VisibilityParams) == 32);
static_assert(sizeof(Bvh4Node) == 128 && offsetof(Bvh4Node, child) == 96 && offsetof(Bvh4Node, count) == 112);
}  // namespace ooc::layout
#endif

#endif  // OOC_SHADE_VISIBILITY_LAYOUT_GLSL
