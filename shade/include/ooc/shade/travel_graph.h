// The submatrix–mesh-block graph that the out-of-core scheduler traverses (seed §1.3, §3,
// Algorithm 3 BUILDGRAPH, §3.2 neighbour search).
//
// A vertex u_ij pairs submatrix i with one of its potentially intersected mesh blocks j; a
// submatrix whose shafts hit no geometry has one vertex (i, kNoMeshBlock), which needs only its
// light block. Vertices are stored twice, as the seed's Fig. 1 does: a submatrix data array
// (the vertices of each submatrix, contiguous) and a mesh data array (the vertices of each mesh
// block, contiguous), each with an index array of start offsets (CSR). Inside each list the
// vertices are sorted by the weight of the edge into them from any other vertex of that list
// (then by vertex id), so "the nearest unvisited vertex sharing B_i (or Q_j)" is the first
// unvisited entry of the list (§3.2: "we sort these neighbors by the weights").
//
// Edge weight (§3.2, issue 5): the bytes that must be loaded to move from one vertex to the
// other, i.e. the sizes of the destination's blocks that the source does not share. It is
// directed: (i,j) -> (i,k) costs mesh_block_bytes[k], the reverse mesh_block_bytes[j].
//
// Blocks are what the scheduler loads: submatrix i's light block (submatrix_bytes[i]) and mesh
// block j (mesh_block_bytes[j]). Per-submatrix state (cut + occlusion, state_bytes[i]) is not a
// block: it is allocated, never loaded, so it is no part of an edge weight; the scheduler
// counts it against the budget from the submatrix's first vertex on the path to its last.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace ooc::shade {

// The reserved mesh-block index of a vertex without potential occluder (13 bits all set, the
// largest value the seed's node id can hold, so it never names a real mesh block).
inline constexpr std::uint32_t kNoMeshBlock = 0x1FFF;
// The seed's 32-bit graph node (§1.3): bits 0..12 mesh block, bits 13..31 submatrix.
inline constexpr int kNodeMeshBits = 13;
inline constexpr std::uint32_t kNodeMeshMask = (1u << kNodeMeshBits) - 1;
inline constexpr std::uint32_t kMaxNodeSubmatrices = 1u << (32 - kNodeMeshBits);  // 2^19

enum class BlockKind : std::uint8_t { kSubmatrix = 0, kMesh = 1 };

// One loadable block: submatrix i's light block or mesh block j.
struct BlockId {
  BlockKind kind = BlockKind::kSubmatrix;
  std::uint32_t index = 0;
  bool operator==(const BlockId&) const = default;
};
// Named ...Id so they do not hide ooc::MeshBlock (format/view_chunk.h) inside ooc::shade.
inline constexpr BlockId SubmatrixBlockId(std::uint32_t i) { return {BlockKind::kSubmatrix, i}; }
inline constexpr BlockId MeshBlockId(std::uint32_t j) { return {BlockKind::kMesh, j}; }

struct TravelVertex {
  std::uint32_t submatrix = 0;
  std::uint32_t mesh_block = kNoMeshBlock;
  bool operator==(const TravelVertex&) const = default;
};

// Seed §1.3 node ids. Encode precondition: submatrix < kMaxNodeSubmatrices and mesh_block <=
// kNoMeshBlock (OOC_CHECK). Decode is safe on any value.
std::uint32_t EncodeGraphNode(TravelVertex v);
inline constexpr TravelVertex DecodeGraphNode(std::uint32_t node) {
  return {node >> kNodeMeshBits, node & kNodeMeshMask};
}

// A neighbour of a vertex with the weight of the edge into it.
struct TravelNeighbor {
  std::uint32_t vertex = 0;
  std::uint64_t weight = 0;
  bool operator==(const TravelNeighbor&) const = default;
};

struct TravelGraph {
  std::vector<TravelVertex> vertices;
  // CSR: the vertices of submatrix i are submatrix_vertices[submatrix_offsets[i] ..
  // submatrix_offsets[i+1]), sorted by (mesh_block_bytes of their mesh block, 0 for
  // kNoMeshBlock; vertex id). Same for mesh blocks, sorted by (submatrix_bytes; vertex id).
  // Vertices with kNoMeshBlock appear in no mesh list: they share no mesh block with anyone.
  std::vector<std::uint32_t> submatrix_offsets;  // submatrix_count + 1
  std::vector<std::uint32_t> submatrix_vertices;
  std::vector<std::uint32_t> mesh_offsets;  // mesh_block_count + 1
  std::vector<std::uint32_t> mesh_vertices;
  // Device bytes of each block (what a load uploads) and of each submatrix's state.
  std::vector<std::uint64_t> submatrix_bytes;
  std::vector<std::uint64_t> state_bytes;
  std::vector<std::uint64_t> mesh_block_bytes;

  std::uint32_t vertex_count() const { return std::uint32_t(vertices.size()); }
  std::uint32_t submatrix_count() const { return std::uint32_t(submatrix_bytes.size()); }
  std::uint32_t mesh_block_count() const { return std::uint32_t(mesh_block_bytes.size()); }
  // Blocks as dense keys 0 .. block_count()-1: submatrix i -> i, mesh block j -> S + j.
  std::uint32_t block_count() const { return submatrix_count() + mesh_block_count(); }
  std::uint32_t BlockKey(BlockId b) const {
    return b.kind == BlockKind::kSubmatrix ? b.index : submatrix_count() + b.index;
  }
  BlockId BlockOfKey(std::uint32_t key) const {
    return key < submatrix_count() ? SubmatrixBlockId(key) : MeshBlockId(key - submatrix_count());
  }

  // Preconditions for all accessors: indices in range (they come from a validated graph).
  std::span<const std::uint32_t> VerticesOfSubmatrix(std::uint32_t i) const {
    return {submatrix_vertices.data() + submatrix_offsets[i],
            submatrix_offsets[i + 1] - submatrix_offsets[i]};
  }
  std::span<const std::uint32_t> VerticesOfMeshBlock(std::uint32_t j) const {
    return {mesh_vertices.data() + mesh_offsets[j], mesh_offsets[j + 1] - mesh_offsets[j]};
  }
  std::uint64_t BlockBytes(BlockId b) const {
    return b.kind == BlockKind::kSubmatrix ? submatrix_bytes[b.index] : mesh_block_bytes[b.index];
  }
  // Bytes of mesh block j, 0 for kNoMeshBlock.
  std::uint64_t MeshBytesOrZero(std::uint32_t j) const { return j == kNoMeshBlock ? 0 : mesh_block_bytes[j]; }
  // The blocks vertex v needs (1 or 2): its submatrix block, then its mesh block if any.
  int BlocksOf(std::uint32_t v, BlockId out[2]) const;
  // Bytes of v's blocks (submatrix block + mesh block), without state: its cost from scratch.
  std::uint64_t VertexBytes(std::uint32_t v) const;
  // Bytes to load to move from `from` to `to` (0 for a shared block, else the block's size,
  // summed over to's blocks). EdgeWeight(v, v) == 0.
  std::uint64_t EdgeWeight(std::uint32_t from, std::uint32_t to) const;
  // The vertices sharing v's submatrix or v's mesh block (v excluded), sorted by (weight of
  // the edge from v, vertex id) — seed §3.2. O(deg log deg).
  std::vector<TravelNeighbor> Neighbors(std::uint32_t v) const;
  // Sum of all block bytes (each block once): the compulsory I/O. Saturating.
  std::uint64_t TotalBlockBytes() const;
};

// BUILDGRAPH (Algorithm 3 line 2): the graph of `vertices` over `submatrix_bytes.size()`
// submatrices and `mesh_block_bytes.size()` mesh blocks. state_bytes.size() must equal
// submatrix_bytes.size(). Safe on untrusted input: throws ooc::Error kBadInput for an index out
// of range, a duplicate (i, j) pair, a submatrix without any vertex (its samples would never be
// shaded), a size above 2^56, mismatched array lengths or more than 2^32-1 vertices, and
// kResourceLimit for more than kNoMeshBlock (8191) mesh blocks (raise --block-bytes).
TravelGraph BuildGraph(std::span<const TravelVertex> vertices, std::vector<std::uint64_t> submatrix_bytes,
                       std::vector<std::uint64_t> state_bytes, std::vector<std::uint64_t> mesh_block_bytes);

// The bytes a path loads when only the previous vertex's blocks stay in core (no cache): the
// first vertex's VertexBytes plus each step's EdgeWeight. The measure the deterministic
// strategies minimise greedily. Precondition: every entry < graph.vertex_count() (OOC_CHECK).
std::uint64_t PathEdgeWeight(const TravelGraph& graph, std::span<const std::uint32_t> path);

}  // namespace ooc::shade
