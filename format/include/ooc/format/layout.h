// GPU-side and on-disk struct layouts shared by C++ and GLSL (the host_device.h pattern).
//
// This one header is included by the C++ libraries and, through GL_GOOGLE_include_directive,
// by every compute shader, so a struct is defined exactly once. Every struct is made of 32-bit
// scalars and arrays of them only: such structs have the same bytes in C++, in GLSL std430 and
// in the scalar block layout (no vec3 padding rules involved), and the static_asserts at the
// bottom pin sizes and offsets. Bytes on disk are little-endian; docs/format.md specifies them.
//
// As in the paper's "Data Layout of Hierarchies", the VPL hierarchy is a structure of arrays
// (leaf 36 B, internal node 64 B, plus 8 B of node index per node); the mesh hierarchies are
// binary BVHs ([Stich 2009] SBVH per geometry chunk, [Pantaleoni 2010] HLBVH over the chunks)
// with triangles.
#ifndef OOC_FORMAT_LAYOUT_H
#define OOC_FORMAT_LAYOUT_H

#ifdef __cplusplus
#include <cstddef>
#include <cstdint>
namespace ooc::layout {
using uint = std::uint32_t;
#define OOC_CONST(type, name, value) inline constexpr type name = value;
#else
#define OOC_CONST(type, name, value) const type name = value;
#endif

// ---------------------------------------------------------------------------------------------
// Common constants.
OOC_CONST(uint, kInvalidIndex, 0xFFFFFFFFu)
// Alignment of every array inside a chunk payload: a multiple of any device's
// minStorageBufferOffsetAlignment, so each array can be bound on its own.
OOC_CONST(uint, kArrayAlignment, 256u)

// ---------------------------------------------------------------------------------------------
// Mesh hierarchy: binary BVH node with both children's boxes in the parent (64 B).
// count[k] == 0: child[k] is an internal node index (or kInvalidIndex for an empty slot).
// count[k]  > 0: child[k] is a leaf: primitives [child[k], child[k] + count[k]).
// In a geometry chunk's SBVH the primitives are the chunk's triangle references; in the
// top-level HLBVH they are geometry chunk indices. Node 0 is the root.
struct BvhNode {
  float lo0[3];
  float hi0[3];
  float lo1[3];
  float hi1[3];
  uint child[2];
  uint count[2];
};

// A triangle with its three vertices (48 B; three 16-byte rows, so it can also be fetched as
// three RGBA32F texels). SBVH spatial splits reference a triangle from several leaves, so
// leaves index a triangle reference array (uint) rather than the triangles themselves.
struct Triangle {
  float v0[3];
  uint material;
  float v1[3];
  uint prim_id;  // the triangle's index in the imported scene (for diagnostics)
  float v2[3];
  uint flags;  // kTriangle* bits
};
OOC_CONST(uint, kTriangleEmissive, 1u)
OOC_CONST(uint, kTriangleDoubleSidedEmitter, 2u)

// ---------------------------------------------------------------------------------------------
// VPL hierarchy (the light tree of [Walter 2006], as the paper stores it) as a structure of arrays.
// A child reference with kLightLeafBit set names a leaf (VPL), otherwise an internal node.
OOC_CONST(uint, kLightLeafBit, 0x80000000u)

// The header at the start of a light-tree payload. The arrays follow at the given byte
// offsets from the start of the payload, each kArrayAlignment-aligned:
//   leaf arrays      (leaf_count N, 36 B per leaf):
//     leaf_energy[3N] float, leaf_position[3N] float, leaf_normal[3N] float
//   internal arrays  (internal_count M, 64 B per node):
//     node_energy[3M] float        summed RGB power of the subtree
//     node_cone[4M] float          normal cone: axis xyz, cos(half angle); cos < -1 means "all"
//     node_bounds[6M] float        lo xyz, hi xyz of the subtree's positions
//     node_children[2M] uint       two child references (kLightLeafBit for leaves)
//     node_leaf_count[M] uint      leaves under the node
//   node index       (8 B per node, N + M entries: leaves first, then internal nodes):
//     node_index[2(N+M)] uint      parent internal node (kInvalidIndex at the root), first leaf
//   optional (format 1.2, present when flags has kLightTreeLeafBounce):
//     leaf_bounce[N] uint          the light-path bounce that deposited each VPL (0 = direct
//                                  light: VPLs on emitters and punctual lights), at
//                                  leaf_bounce_offset, after node_index
// Leaves are stored in tree order, so the leaves under a node are
// [first_leaf, first_leaf + leaf_count).
struct LightTreeHeader {
  uint leaf_count;
  uint internal_count;
  uint root;  // child reference of the root (a leaf when the tree has one VPL)
  uint flags;
  uint leaf_energy_offset;
  uint leaf_position_offset;
  uint leaf_normal_offset;
  uint node_energy_offset;
  uint node_cone_offset;
  uint node_bounds_offset;
  uint node_children_offset;
  uint node_leaf_count_offset;
  uint node_index_offset;
  uint leaf_bounce_offset;  // kLightTreeLeafBounce: byte offset of leaf_bounce; else 0 (1.0/1.1: reserved)
  uint reserved[2];
};
// LightTreeHeader::flags bit defined by the format (the other bits are the builder's): the
// payload carries the leaf_bounce array.
OOC_CONST(uint, kLightTreeLeafBounce, 2u)
// Format 1.5: a compact light block (kind light_block only; docs/format.md §1.9.1): the same
// header, other arrays (RGB9E5 leaf energies, octahedral normals and cone axes, 16-bit node
// bounds in the block's box, two link words per node, no node index, one indirect bit per leaf).
// With kLightTreeRawNormals the leaf normals stay three floats (a spot or directional VPL).
OOC_CONST(uint, kLightTreeCompact, 4u)
OOC_CONST(uint, kLightTreeRawNormals, 8u)
OOC_CONST(uint, kCompactNormalZero, 0x80000000u)      // a compact leaf normal: the zero normal
OOC_CONST(uint, kCompactFirstChildLeaf, 0x80000000u)  // a link word: child 0 is the first leaf
OOC_CONST(uint, kLightTreeLeafBytes, 36u)
OOC_CONST(uint, kLightTreeInternalBytes, 64u)
OOC_CONST(uint, kLightTreeIndexBytes, 8u)

// ---------------------------------------------------------------------------------------------
// Surface samples of a view (48 B): what primary visibility found, one per pixel sample.
struct SurfaceSample {
  float position[3];
  uint material;
  float normal[3];  // shading normal, already flipped toward wo
  uint pixel;       // y * width + x
  float wo[3];      // unit direction from the sample toward the camera
  float weight;     // 1 / spp
};
// Set in SurfaceSample::material when the camera sees the back (clockwise) side of the surface:
// reflection is two-sided, but an emitter shows its radiance only on its front side.
OOC_CONST(uint, kSampleBackFace, 0x80000000u)
OOC_CONST(uint, kSampleMaterialMask, 0x7FFFFFFFu)

// A submatrix of the light transport matrix (16 B): a contiguous range of a view's samples
// (samples are stored in sample-tree order) against one light block's light subtree.
struct SubmatrixRecord {
  uint sample_first;
  uint sample_count;
  uint light_block;
  uint light_root;  // child reference of the subtree's root inside the light block's tree
};

// Materials (48 B). diffuse: Lambertian albedo; specular + roughness: a glossy lobe;
// emission: radiance of an emitter (front side unless kMaterialDoubleSided).
struct Material {
  float diffuse[3];
  float roughness;
  float specular[3];
  uint flags;
  float emission[3];
  float reserved;
};
OOC_CONST(uint, kMaterialEmissive, 1u)
OOC_CONST(uint, kMaterialGlossy, 2u)
OOC_CONST(uint, kMaterialDoubleSided, 4u)

#ifdef __cplusplus
#undef OOC_CONST
static_assert(sizeof(BvhNode) == 64 && offsetof(BvhNode, child) == 48 && offsetof(BvhNode, count) == 56);
static_assert(sizeof(Triangle) == 48 && offsetof(Triangle, v1) == 16 && offsetof(Triangle, v2) == 32);
static_assert(sizeof(LightTreeHeader) == 64 && offsetof(LightTreeHeader, leaf_bounce_offset) == 52);
static_assert(3 * 4 * 3 == kLightTreeLeafBytes);  // energy, position, normal
static_assert(4 * (3 + 4 + 6 + 2 + 1) == kLightTreeInternalBytes);
static_assert(sizeof(SurfaceSample) == 48 && offsetof(SurfaceSample, wo) == 32);
static_assert(sizeof(SubmatrixRecord) == 16);
static_assert(sizeof(Material) == 48 && offsetof(Material, emission) == 32);
}  // namespace ooc::layout
#endif

#endif  // OOC_FORMAT_LAYOUT_H
