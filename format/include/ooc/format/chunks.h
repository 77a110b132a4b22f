// In-memory forms of the typed chunk payloads, with their encoders and validating decoders.
// The bytes are specified in docs/format.md; the element structs come from layout.h.
//
// Decoders are safe on untrusted input: every count and offset is checked against the payload
// size by subtraction, and indices inside the hierarchies are checked to stay in range, so a
// kernel or traversal that trusts a decoded chunk cannot read out of bounds.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "ooc/format/bounds.h"
#include "ooc/format/layout.h"

namespace ooc {

// ---------------------------------------------------------------------------------------------
// Geometry chunk payload (ChunkKind::kGeometry), docs/format.md "Geometry chunk":
//   GeometryChunkHeader (64 B) at offset 0, then BvhNode[node_count], uint32 refs[ref_count]
//   and Triangle[triangle_count] at the header's offsets, each kArrayAlignment (256)-aligned,
//   in that order, zero padding between them.
// Host-side description of the header bytes (all little-endian):
//   0 u32 node_count    4 u32 ref_count    8 u32 triangle_count   12 u32 flags (0)
//  16 f32 bounds[6] (lo xyz, hi xyz)      40 u32 nodes_offset    44 u32 refs_offset
//  48 u32 triangles_offset                52 u32 reserved[3] (0)
struct GeometryChunkHeader {
  std::uint32_t node_count = 0;
  std::uint32_t ref_count = 0;
  std::uint32_t triangle_count = 0;
  std::uint32_t flags = 0;
  float bounds[6] = {};
  std::uint32_t nodes_offset = 0;
  std::uint32_t refs_offset = 0;
  std::uint32_t triangles_offset = 0;
  std::uint32_t reserved[3] = {};
};
static_assert(sizeof(GeometryChunkHeader) == 64);
inline constexpr std::size_t kGeometryChunkHeaderBytes = 64;

// A geometry chunk: its triangles and their SBVH (CONSTRUCTSBVH of Algorithm 1 of the paper).
// SBVH leaves index `refs` (spatial splits reference one triangle from several leaves);
// refs index `triangles`.
//
// Invariants the decoder enforces (and the encoder checks): every internal child index is
// greater than its parent's index and < nodes.size() (so traversal terminates), every leaf
// range lies within refs, every ref < triangles.size(), no NaN in node boxes, finite triangle
// vertices, no NaN in bounds. An empty chunk has no nodes, refs or triangles; a non-empty one
// has at least one node.
struct GeometryChunk {
  std::vector<layout::BvhNode> nodes;  // node 0 is the root
  std::vector<std::uint32_t> refs;
  std::vector<layout::Triangle> triangles;
  Bounds3 bounds;
};
// Lays out the payload. Precondition: `chunk` satisfies the invariants above (OOC_CHECK).
std::vector<std::byte> EncodeGeometryChunk(const GeometryChunk& chunk);
// Throws Error(kBadInput) with `where` (e.g. "chunk 12 (geometry) at byte offset 81920") in
// the message. Safe on untrusted input.
GeometryChunk DecodeGeometryChunk(std::span<const std::byte> payload, const std::string& where);
// Reads and validates only the payload's header (counts, offsets, sizes), not the arrays:
// for a loader that uploads the payload as is and binds the arrays at these offsets.
// Safe on untrusted input; the arrays still need DecodeGeometryChunk's checks before a
// kernel may trust their indices.
GeometryChunkHeader DecodeGeometryChunkHeader(std::span<const std::byte> payload, const std::string& where);

// ---------------------------------------------------------------------------------------------
// Light-tree payload (ChunkKind::kLights, the paper's "Data Layout of Hierarchies"):
// layout::LightTreeHeader (64 B) at offset 0, then the SoA arrays at the header's offsets, each
// 256-aligned, in the order of the header's offset fields, zero padding between them. Format 1.2
// adds the optional leaf_bounce array after node_index (header flag layout::kLightTreeLeafBounce,
// leaf_bounce_offset); payloads without it (1.0, 1.1, and trees whose builder knows no bounces)
// still decode.
//
// A light tree (as the paper stores it) in SoA form, exactly the arrays of
// layout::LightTreeHeader.
// Invariants the decoder enforces (and the encoder checks): a full binary tree reached from
// `root` that visits every leaf and every internal node exactly once; leaves in tree order (a
// node's leaves are [first_leaf, first_leaf + leaf_count), its children's ranges adjacent);
// node_leaf_count and node_index (parent, first leaf) consistent with the tree; all floats
// finite and energies >= 0; leaf_bounce empty or one entry per leaf. An empty tree has no
// leaves, no internal nodes and root == kInvalidIndex.
struct LightTree {
  std::uint32_t root = layout::kInvalidIndex;  // child reference (kLightLeafBit for a leaf)
  // The builder's bits. The format's own bit layout::kLightTreeLeafBounce is never set here:
  // the encoder derives it from leaf_bounce and the decoder clears it.
  std::uint32_t flags = 0;
  std::vector<float> leaf_energy, leaf_position, leaf_normal;  // 3 per leaf
  std::vector<float> node_energy;                              // 3 per internal node
  std::vector<float> node_cone;                                // 4 per internal node
  std::vector<float> node_bounds;                              // 6 per internal node
  std::vector<std::uint32_t> node_children;                    // 2 per internal node
  std::vector<std::uint32_t> node_leaf_count;                  // 1 per internal node
  std::vector<std::uint32_t> node_index;                       // 2 per node, leaves first
  // Per leaf (in leaf order): the bounce of the light path that deposited the VPL, 0 for
  // direct light. Empty when unknown (payloads before format 1.2, top-level trees).
  std::vector<std::uint32_t> leaf_bounce;
  bool has_leaf_bounce() const { return !leaf_bounce.empty(); }
  std::uint32_t leaf_count() const { return std::uint32_t(leaf_energy.size() / 3); }
  std::uint32_t internal_count() const { return std::uint32_t(node_energy.size() / 3); }
};
// Lays out the payload. Precondition: `tree` satisfies the invariants above (OOC_CHECK).
std::vector<std::byte> EncodeLightTree(const LightTree& tree);
// The bytes EncodeLightTree writes for a tree of `leaves` leaves and `internals` internal nodes,
// with or without the leaves' bounce array (the same layout, so the two cannot differ).
std::uint64_t LightTreePayloadBytes(std::uint64_t leaves, std::uint64_t internals, bool bounce);
// Format 1.5's compact light block (docs/format.md §1.9.1, flag layout::kLightTreeCompact), what
// prep writes for ChunkKind::kLightBlock: about half the bytes of EncodeLightTree's layout.
// Leaf energies become RGB9E5 words times a block scale (each channel within 2^-9 of the leaf's
// largest), leaf normals octahedral 15 + 15 bits (spot or directional VPLs in the block: the
// floats as they are), node bounds 16-bit offsets in the block's box rounded outward, cone axes
// octahedral 16 + 16 bits with the cone widened by the axis's and the leaf normals' rounding,
// node energies the sums of the leaves' decoded energies rounded up; positions stay floats. So
// every node's bound still bounds its leaves as the kernels decode them. leaf_bounce keeps only
// whether a bounce is 0. Precondition (OOC_CHECK): `tree` is valid and laid out as
// ExtractLightBlock lays it out: internal nodes in pre-order, child 0 first (so an internal child
// 0 of node j is node j + 1 and a leaf child 0 is j's first leaf).
std::vector<std::byte> EncodeCompactLightBlock(const LightTree& tree);
// Its payload bytes for `leaves` leaves and `internals` internal nodes.
std::uint64_t CompactLightBlockPayloadBytes(std::uint64_t leaves, std::uint64_t internals, bool bounce,
                                            bool raw_normals);
// Throws Error(kBadInput) naming `where`. Safe on untrusted input. Reads both layouts; a compact
// block decodes to the values the kernels read (leaf_bounce 0 or 1).
LightTree DecodeLightTree(std::span<const std::byte> payload, const std::string& where);
// The same with `validate` false: the header and the arrays' extents are checked, the tree is
// not (ValidateLightTree). Only for a payload whose bytes were decoded with validation before and
// are known to be unchanged (prep's reload of a chunk it wrote, whose checksum the read checked).
LightTree DecodeLightTree(std::span<const std::byte> payload, const std::string& where, bool validate);
// Reads and validates the payload's layout::LightTreeHeader only (counts, aligned offsets,
// arrays within the payload and not overlapping). Safe on untrusted input.
layout::LightTreeHeader DecodeLightTreeHeader(std::span<const std::byte> payload, const std::string& where);
// Checks the LightTree invariants above on an in-memory tree; throws Error(kBadInput) naming
// `where` (the decoder calls it; prep may call it on what it built).
void ValidateLightTree(const LightTree& tree, const std::string& where);

// The child reference of leaf i / internal node i.
inline constexpr std::uint32_t LightLeafRef(std::uint32_t leaf) { return leaf | layout::kLightLeafBit; }
inline constexpr bool IsLightLeafRef(std::uint32_t ref) { return (ref & layout::kLightLeafBit) != 0; }
inline constexpr std::uint32_t LightRefIndex(std::uint32_t ref) { return ref & ~layout::kLightLeafBit; }

// ---------------------------------------------------------------------------------------------
// Materials payload (ChunkKind::kMaterials): layout::Material[item_count], 48 B each, no
// header. The decoder rejects a size that is not a multiple of 48, non-finite or negative
// colours, and flags outside kMaterialEmissive | kMaterialGlossy | kMaterialDoubleSided.
std::vector<std::byte> EncodeMaterials(std::span<const layout::Material> materials);
std::vector<layout::Material> DecodeMaterials(std::span<const std::byte> payload, const std::string& where);

}  // namespace ooc
