// The submatrix–mesh-block graph that the out-of-core scheduler traverses (the paper's "Data
// Layout of the Graph", BUILDGRAPH of Algorithm 3, and "Neighbor Searching in Graph").
//
// A vertex u_ij pairs submatrix i with one of its potentially intersected mesh blocks j; a
// submatrix whose shafts hit no geometry has one vertex (i, kNoMeshBlock), which needs only its
// light block. Vertices are stored twice, as the paper's Fig. 1 does: a submatrix data array
// (the vertices of each submatrix, contiguous) and a mesh data array (the vertices of each mesh
// block, contiguous), each with an index array of start offsets (CSR). Inside each list the
// vertices are sorted by the bytes of the block the list does not share (then by light block
// and vertex id), so "the nearest unvisited vertex sharing B_i (or Q_j)" is the first unvisited
// entry of the list ("Neighbor Searching in Graph": "we sort these neighbors by the weights").
//
// Blocks are what the scheduler loads: light blocks and mesh blocks of the archive. Submatrix i
// reads light block submatrix_light_block[i]; PACKCHUNKINTOBLOCK gives several submatrices the
// same light block (PARTITIONMATRIX splits the samples against one light subtree), and a pass of
// --exact is a submatrix of its own over the same block. The block is loaded once for all of
// them, so every count here — residency, edge weights, the simulator, the compulsory I/O — is
// by light block, never by submatrix.
//
// Edge weight (the paper's "Neighbor Searching in Graph"): the bytes that must be loaded to move
// from one vertex to the other, i.e. the sizes of the destination's blocks that the source does
// not share. It is directed: (i,j) -> (i,k) costs mesh_block_bytes[k], the reverse
// mesh_block_bytes[j].
//
// Per-submatrix state (its samples' cuts with their occluded flags, state_bytes[i]) is not a block: it is
// allocated, never loaded, so it is no part of an edge weight; the scheduler counts it against the budget
// from the submatrix's first vertex on the path to its last.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace ooc::shade {

// The reserved mesh-block index of a vertex without potential occluder (13 bits all set, the
// largest value the paper's node id can hold, so it never names a real mesh block).
inline constexpr std::uint32_t kNoMeshBlock = 0x1FFF;
// The paper's 32-bit graph node ("Data Layout of the Graph"): bits 0..12 mesh block, bits
// 13..31 submatrix.
inline constexpr int kNodeMeshBits = 13;
inline constexpr std::uint32_t kNodeMeshMask = (1u << kNodeMeshBits) - 1;
inline constexpr std::uint32_t kMaxNodeSubmatrices = 1u << (32 - kNodeMeshBits);  // 2^19

enum class BlockKind : std::uint8_t { kLight = 0, kMesh = 1 };

// One loadable block: light block l or mesh block j.
struct BlockId {
  BlockKind kind = BlockKind::kLight;
  std::uint32_t index = 0;
  bool operator==(const BlockId&) const = default;
};
// Named ...Id so they do not hide ooc::MeshBlock (ooc/format/view_chunk.h) inside ooc::shade.
inline constexpr BlockId LightBlockId(std::uint32_t l) { return {BlockKind::kLight, l}; }
inline constexpr BlockId MeshBlockId(std::uint32_t j) { return {BlockKind::kMesh, j}; }

struct TravelVertex {
  std::uint32_t submatrix = 0;
  std::uint32_t mesh_block = kNoMeshBlock;
  bool operator==(const TravelVertex&) const = default;
};

// The paper's node ids ("Data Layout of the Graph"). Encode precondition: submatrix <
// kMaxNodeSubmatrices and mesh_block <= kNoMeshBlock (OOC_CHECK). Decode is safe on any value.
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
  // kNoMeshBlock; vertex id). Same for mesh blocks, sorted by (their light block's bytes, light
  // block, vertex id), so the vertices of one light block are adjacent. Vertices with
  // kNoMeshBlock appear in no mesh list: they share no mesh block with anyone.
  std::vector<std::uint32_t> submatrix_offsets;  // submatrix_count + 1
  std::vector<std::uint32_t> submatrix_vertices;
  std::vector<std::uint32_t> mesh_offsets;  // mesh_block_count + 1
  std::vector<std::uint32_t> mesh_vertices;
  // CSR: the submatrices reading light block l, in index order.
  std::vector<std::uint32_t> light_offsets;  // light_block_count + 1
  std::vector<std::uint32_t> light_submatrices;
  // The light block of each submatrix.
  std::vector<std::uint32_t> submatrix_light_block;
  // Device bytes of each block (what a load uploads) and of each submatrix's state.
  std::vector<std::uint64_t> light_block_bytes;
  std::vector<std::uint64_t> state_bytes;
  std::vector<std::uint64_t> mesh_block_bytes;

  std::uint32_t vertex_count() const { return std::uint32_t(vertices.size()); }
  std::uint32_t submatrix_count() const { return std::uint32_t(state_bytes.size()); }
  std::uint32_t light_block_count() const { return std::uint32_t(light_block_bytes.size()); }
  std::uint32_t mesh_block_count() const { return std::uint32_t(mesh_block_bytes.size()); }
  // Blocks as dense keys 0 .. block_count()-1: light block l -> l, mesh block j -> L + j.
  std::uint32_t block_count() const { return light_block_count() + mesh_block_count(); }
  std::uint32_t BlockKey(BlockId b) const {
    return b.kind == BlockKind::kLight ? b.index : light_block_count() + b.index;
  }
  BlockId BlockOfKey(std::uint32_t key) const {
    return key < light_block_count() ? LightBlockId(key) : MeshBlockId(key - light_block_count());
  }
  // The light block vertex v reads, and its key (== the light block index).
  std::uint32_t LightBlockOf(std::uint32_t v) const { return submatrix_light_block[vertices[v].submatrix]; }
  // Bytes of submatrix i's light block.
  std::uint64_t LightBytesOfSubmatrix(std::uint32_t i) const {
    return light_block_bytes[submatrix_light_block[i]];
  }
  std::span<const std::uint32_t> SubmatricesOfLightBlock(std::uint32_t l) const {
    return {light_submatrices.data() + light_offsets[l], light_offsets[l + 1] - light_offsets[l]};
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
    return b.kind == BlockKind::kLight ? light_block_bytes[b.index] : mesh_block_bytes[b.index];
  }
  // Bytes of mesh block j, 0 for kNoMeshBlock.
  std::uint64_t MeshBytesOrZero(std::uint32_t j) const { return j == kNoMeshBlock ? 0 : mesh_block_bytes[j]; }
  // The blocks vertex v needs (1 or 2): its light block, then its mesh block if any.
  int BlocksOf(std::uint32_t v, BlockId out[2]) const;
  // Bytes of v's blocks (light block + mesh block), without state: its cost from scratch.
  std::uint64_t VertexBytes(std::uint32_t v) const;
  // Bytes to load to move from `from` to `to` (0 for a shared block, else the block's size,
  // summed over to's blocks). EdgeWeight(v, v) == 0.
  std::uint64_t EdgeWeight(std::uint32_t from, std::uint32_t to) const;
  // The vertices sharing v's light block (through the submatrix arrays of every submatrix that
  // reads it: v's own first) or v's mesh block (v excluded, each once), sorted by (weight of the
  // edge from v, vertex id), as in the paper's "Neighbor Searching in Graph". O(deg log deg).
  std::vector<TravelNeighbor> Neighbors(std::uint32_t v) const;
  // Sum of the bytes of every block some vertex needs, each once: the compulsory I/O.
  // Saturating.
  std::uint64_t TotalBlockBytes() const;
};

// BUILDGRAPH (Algorithm 3 line 2): the graph of `vertices` over `state_bytes.size()`
// submatrices, submatrix i reading light block submatrix_light_block[i] of
// `light_block_bytes.size()`, and `mesh_block_bytes.size()` mesh blocks. Safe on untrusted
// input: throws ooc::Error kBadInput for an index out of range, a duplicate (i, j) pair, a
// submatrix without any vertex (its samples would never be shaded), a size above 2^56,
// mismatched array lengths or more than 2^32-1 vertices, and kResourceLimit for more than
// kNoMeshBlock (8191) mesh blocks (raise --block-bytes).
TravelGraph BuildGraph(std::span<const TravelVertex> vertices,
                       std::vector<std::uint32_t> submatrix_light_block,
                       std::vector<std::uint64_t> light_block_bytes, std::vector<std::uint64_t> state_bytes,
                       std::vector<std::uint64_t> mesh_block_bytes);
// The same where every submatrix has a light block of its own (light block i of
// submatrix_bytes[i] bytes), as in the paper's figures; used by tests and benches of the
// strategies.
TravelGraph BuildGraph(std::span<const TravelVertex> vertices, std::vector<std::uint64_t> submatrix_bytes,
                       std::vector<std::uint64_t> state_bytes, std::vector<std::uint64_t> mesh_block_bytes);

// The bytes a path loads when only the previous vertex's blocks stay in core (no cache): the
// first vertex's VertexBytes plus each step's EdgeWeight. The measure the deterministic
// strategies minimise greedily. Precondition: every entry < graph.vertex_count() (OOC_CHECK).
std::uint64_t PathEdgeWeight(const TravelGraph& graph, std::span<const std::uint32_t> path);

}  // namespace ooc::shade
