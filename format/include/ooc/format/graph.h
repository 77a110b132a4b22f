// The submatrix-geometry graph of the paper's "Data Layout of the Graph" (BUILDGRAPH, Algorithm 3)
// and its file.
//
// A graph vertex pairs a submatrix with one mesh block it potentially intersects. Vertices are
// stored twice, as Figure 1 of the paper shows: a submatrix data array in submatrix order and a
// mesh data array in mesh-block order, each with an index array of start offsets. A vertex is
// a 32-bit node id: bits 0-12 the mesh block, bits 13-31 the submatrix. A scene that needs
// wider ids is an error naming the option to raise, never a wrap.
//
// The graph file ("OOCGRAPH", docs/format.md "Graph file") holds exactly those four arrays.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

namespace ooc {

inline constexpr int kNodeIdMeshBlockBits = 13;
inline constexpr std::uint32_t kMaxMeshBlocks = 1u << kNodeIdMeshBlockBits;          // 8192
inline constexpr std::uint32_t kMaxSubmatrices = 1u << (32 - kNodeIdMeshBlockBits);  // 524288
inline constexpr std::uint32_t kNodeIdMeshBlockMask = kMaxMeshBlocks - 1;

// The node id of (submatrix, mesh_block). Throws Error(kResourceLimit) when either does not
// fit its bits: "more than 8192 mesh blocks: raise --block-bytes" or "more than 524288
// submatrices: raise --device-budget".
std::uint32_t MakeNodeId(std::uint32_t submatrix, std::uint32_t mesh_block);
constexpr std::uint32_t NodeIdMeshBlock(std::uint32_t id) { return id & kNodeIdMeshBlockMask; }
constexpr std::uint32_t NodeIdSubmatrix(std::uint32_t id) { return id >> kNodeIdMeshBlockBits; }

// A vertex before it is packed into a node id.
struct GraphVertex {
  std::uint32_t submatrix = 0;
  std::uint32_t mesh_block = 0;
  bool operator==(const GraphVertex&) const = default;
};

// The graph: both orderings of the same vertex set.
//   submatrix_data: node ids sorted by (submatrix, mesh block);
//   submatrix_index[i] .. submatrix_index[i + 1]: the vertices of submatrix i;
//   mesh_data: node ids sorted by (mesh block, submatrix);
//   mesh_index[j] .. mesh_index[j + 1]: the vertices of mesh block j.
// Each index array has count + 1 entries, starts at 0 and ends at vertex_count().
struct Graph {
  std::uint32_t submatrix_count = 0;
  std::uint32_t mesh_block_count = 0;
  std::vector<std::uint32_t> submatrix_data;
  std::vector<std::uint64_t> submatrix_index{0};
  std::vector<std::uint32_t> mesh_data;
  std::vector<std::uint64_t> mesh_index{0};

  std::uint64_t vertex_count() const { return submatrix_data.size(); }
  // Node ids of the vertices of submatrix i (sorted by mesh block). Precondition: i < count.
  std::span<const std::uint32_t> SubmatrixVertices(std::uint32_t i) const;
  // Node ids of the vertices of mesh block j (sorted by submatrix). Precondition: j < count.
  std::span<const std::uint32_t> MeshBlockVertices(std::uint32_t j) const;
  bool operator==(const Graph&) const = default;
};

// BUILDGRAPH: fills both orderings from a vertex list (any order; duplicates are merged).
// Throws Error(kResourceLimit) when the counts do not fit the node id (see MakeNodeId).
// Precondition (OOC_CHECK): every vertex's submatrix < submatrix_count and mesh block <
// mesh_block_count.
Graph BuildGraph(std::uint32_t submatrix_count, std::uint32_t mesh_block_count,
                 std::span<const GraphVertex> vertices);

// Checks everything ReadGraphFile promises (below) on an in-memory graph; throws
// Error(kBadInput) prefixed with `name`.
void ValidateGraph(const Graph& graph, const std::string& name);

inline constexpr std::uint16_t kGraphVersionMajor = 1;
inline constexpr std::uint16_t kGraphVersionMinor = 0;
inline constexpr std::uint32_t kKnownGraphRequiredFeatures = 0;  // none in 1.0
inline constexpr std::size_t kGraphHeaderBytes = 64;
inline constexpr char kGraphMagic[8] = {'O', 'O', 'C', 'G', 'R', 'A', 'P', 'H'};

// The graph file's bytes (header + the four arrays). Precondition: ValidateGraph passes.
std::vector<std::byte> EncodeGraphFile(const Graph& graph);
// Writes `path + ".tmp-<pid>"`, fsyncs and renames to `path`. Throws Error(kWriteFailure)
// naming the path and errno text; leaves no file at `path` on failure.
void WriteGraphFile(const Graph& graph, const std::filesystem::path& path);

// Read and validate a graph file: magic, version (newer major → kUnsupported), unknown
// required flags (kUnsupported), header and data checksums, exact file size, every id in
// range, index arrays monotone from 0 to the vertex count, each data array sorted with its
// vertices inside their segment, and both arrays holding the same vertex set. Anything else
// throws Error(kBadInput) with the file name and byte offset. Safe on untrusted input.
Graph ReadGraphFile(const std::filesystem::path& path);
// The same through an already-open descriptor (read with pread; the caller keeps it); `name`
// prefixes messages. Throws kBadInput when fd is not a regular file.
Graph ReadGraphFd(int fd, const std::string& name);
Graph GraphFromMemory(std::span<const std::byte> bytes, const std::string& name = "<memory>");

}  // namespace ooc
