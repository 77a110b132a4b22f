// PACKCHUNKINTOBLOCK (Algorithm 1 of the paper, line 24): submatrices and mesh chunks packed into
// the blocks that are the I/O units of shading, and the vertices of the submatrix-geometry
// graph (the paper's "Data Layout of the Graph": one vertex per submatrix and potentially intersected
// mesh block).
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "ooc/prep/view/partition.h"

namespace ooc::prep {

// Graph node ids are 32 bits: bits 0-12 mesh block, bits 13-31 submatrix (the paper's
// "Data Layout of the Graph").
// Mesh block ids 0 .. kMaxMeshBlocks - 1 name blocks; kNoMeshBlock (the largest 13-bit value)
// is reserved for the one vertex of a submatrix with no potentially intersected mesh chunk:
// all its shadow rays are unoccluded, so that vertex needs no mesh data and no shadow rays.
inline constexpr std::uint32_t kNoMeshBlock = 0x1FFFu;
inline constexpr std::uint32_t kMaxMeshBlocks = kNoMeshBlock;  // 8191 usable ids

// One distinct light subtree used by submatrices (the light block holds that subtree).
struct LightBlock {
  LightNodeRef node;
  std::uint64_t leaf_count = 0;
  std::vector<std::uint32_t> submatrices;  // the submatrices that use it, ascending
};

// Mesh chunks with identical intersection status over all submatrices, within block_bytes.
struct MeshBlock {
  std::vector<std::uint32_t> chunks;  // ascending chunk indices
  std::uint64_t bytes = 0;            // sum of the chunks' bytes
};

struct GraphVertex {
  std::uint32_t submatrix;
  std::uint32_t mesh_block;  // or kNoMeshBlock
  friend bool operator==(const GraphVertex&, const GraphVertex&) = default;
};

struct PackResult {
  std::vector<LightBlock> light_blocks;              // in order of first use by submatrix index
  std::vector<MeshBlock> mesh_blocks;                // in order of their first chunk
  std::vector<std::uint32_t> submatrix_light_block;  // per submatrix: its light block
  std::vector<GraphVertex> vertices;                 // sorted by (submatrix, mesh_block)
  std::vector<std::uint32_t> chunk_mesh_block;       // per chunk: its block, or kNoMeshBlock
};

// PACKCHUNKINTOBLOCK: light blocks = the distinct light node refs of the submatrices (one block
// each, recording its submatrices); mesh blocks = the chunks grouped by identical bit column
// (bit c of every submatrix's potential_mesh_chunks), each group cut, in chunk order, into
// blocks whose total bytes fit block_bytes; chunks whose column is all zero belong to no block.
// Vertices: (s, b) for each mesh block b with a chunk potentially intersected by submatrix s;
// a submatrix with none gets the single vertex (s, kNoMeshBlock).
// Preconditions: chunk_bytes.size() is the mesh chunk count and every submatrix has
// ceil(count / 64) bit words with no bit set at or beyond the count.
// Throws Error(kResourceLimit) when a chunk that belongs to a block exceeds block_bytes
// ("raise --block-bytes to at least N"), when the mesh blocks exceed kMaxMeshBlocks
// ("raise --block-bytes") and when the submatrices exceed kMaxSubmatrices
// ("raise --device-budget").
PackResult PackChunkIntoBlock(std::span<const Submatrix> submatrices,
                              std::span<const std::uint64_t> chunk_bytes, std::uint64_t block_bytes);

}  // namespace ooc::prep
