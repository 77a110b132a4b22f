// The geometry half of Algorithm 1 of the paper (lines 2–9): OUTOFCORESORTTRIANGLES, then
// READCHUNK / CONSTRUCTSBVH / CREATEANDSTREAMOUTCHUNK per chunk, then CONSTRUCTHIGHLEVELHLBVH
// over the chunks' bounds. Only the bounds of a chunk stay in memory after it is streamed.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <vector>

#include "ooc/format/chunks.h"
#include "ooc/format/layout.h"
#include "ooc/prep/geometry/external_sort.h"
#include "ooc/prep/import/scene.h"

namespace ooc::prep {

struct GeometryStageResult {
  std::vector<Bounds3> chunk_bounds;           // per chunk, in chunk order
  std::vector<std::uint64_t> chunk_triangles;  // triangles per chunk
  std::vector<layout::BvhNode> top_level;      // the HLBVH over the chunks (leaf = chunk index)
  Bounds3 scene_bounds;                        // of all vertices
  std::uint64_t sort_runs = 0;                 // runs the external sort spilled (0: in memory)
  std::uint64_t references = 0;                // SBVH triangle references of all chunks
};

// Host memory a chunk under construction takes per triangle (its triangles, Embree's build
// primitives with room for spatial splits, build nodes and the flattened SBVH): the external
// sort gets --host-budget minus this times --chunk-triangles.
inline constexpr std::uint64_t kChunkBytesPerTriangle = 384;

// Runs Algorithm 1 lines 2–9 on scene (in memory or streamed; see scene.h). Sorted triangles are cut into
// ceil(N / chunk_triangles) chunks whose sizes differ by at most one; each chunk gets its SBVH
// and goes to stream_out(chunk_index, chunk) in index order, then is dropped. The sort keeps
// at most host_budget bytes (less the chunk under construction) in memory and spills runs to
// temp_dir. Errors: kBadArguments for chunk_triangles == 0; kResourceLimit when host_budget
// cannot hold one chunk plus the sorter's minimum, or for 2^32 triangles or more; kBadInput
// for a non-finite vertex or a material index out of range; kWriteFailure for the sort's
// temporary files; whatever stream_out throws propagates. An empty scene gives no chunks.
GeometryStageResult BuildGeometryChunks(
    const Scene& scene, std::uint64_t chunk_triangles, std::uint64_t host_budget,
    const std::filesystem::path& temp_dir,
    const std::function<void(std::uint32_t chunk_index, const GeometryChunk&)>& stream_out);

// The payloads `encode` makes of a chunk (e.g. its geometry and shading chunks), for stream_out.
using EncodedChunk = std::vector<std::vector<std::byte>>;

// The same, with the work per chunk on worker threads: the merge of the sort runs goes on while
// up to kGeometryChunksInFlight chunks get their SBVH (one build at a time: Embree's own
// threads parallelise it) and `encode` (on any worker thread, several chunks at once, so it
// must be thread-safe) makes their payloads; stream_out then gets the chunk and the payloads
// in chunk index order on the calling thread. The chunks in flight take their
// kChunkBytesPerTriangle from the sort's share of host_budget (fewer are in flight where it
// cannot spare them), so peak memory stays as above. Errors as above; an exception of
// `encode` propagates from here.
GeometryStageResult BuildGeometryChunks(
    const Scene& scene, std::uint64_t chunk_triangles, std::uint64_t host_budget,
    const std::filesystem::path& temp_dir,
    const std::function<EncodedChunk(std::uint32_t chunk_index, const GeometryChunk&)>& encode,
    const std::function<void(std::uint32_t chunk_index, const GeometryChunk&, EncodedChunk&&)>& stream_out);

// Most chunks BuildGeometryChunks keeps being built and encoded at once (besides the one the
// merge fills).
inline constexpr unsigned kGeometryChunksInFlight = 3;

// ---- the steps, exposed for tests and for the VPL half of Algorithm 1 -----------------------

// Bounds of all vertices; throws Error(kBadInput) naming the first triangle with a
// non-finite vertex (in memory; a streamed scene's import already dropped those).
Bounds3 SceneBounds(const Scene& scene);

// The record OUTOFCORESORTTRIANGLES sorts for scene triangle `index` (< triangle_count()):
// vertices, material, prim_id = index, flags kTriangleEmissive (material emissive) and
// kTriangleDoubleSidedEmitter (emissive and kMaterialDoubleSided). Throws Error(kBadInput) for
// a material out of range. The second form takes the triangle already read (`s`).
layout::Triangle MakeSortRecord(const Scene& scene, std::uint64_t index);
layout::Triangle MakeSortRecord(const Scene& scene, std::uint64_t index, const SceneTriangle& s);

// OUTOFCORESORTTRIANGLES: adds every triangle to sorter, keyed by the Morton code of its
// centroid in scene_bounds. A streamed scene's triangles are read front to back from its file.
void OutOfCoreSortTriangles(const Scene& scene, const Bounds3& scene_bounds,
                            ExternalSorter<layout::Triangle>& sorter);

// Sizes of the chunks READCHUNK cuts from `total` sorted elements: ceil(total / chunk)
// chunks, the first (total mod n) of them one larger. chunk must be > 0.
std::vector<std::uint64_t> ChunkSizes(std::uint64_t total, std::uint64_t chunk);

// READCHUNK over the sorted stream: Push() appends one element and returns true when that
// completed the current chunk, which chunk() then holds until the next Push().
class ChunkReader {
 public:
  ChunkReader(std::uint64_t total, std::uint64_t chunk);
  bool ReadChunk(const layout::Triangle& triangle);
  const std::vector<layout::Triangle>& chunk() const { return current_; }
  // Moves the completed chunk out (chunk() is then empty).
  std::vector<layout::Triangle> TakeChunk() { return std::move(current_); }
  std::uint32_t chunk_index() const { return std::uint32_t(next_ - 1); }
  std::size_t chunk_count() const { return sizes_.size(); }

 private:
  std::vector<std::uint64_t> sizes_;
  std::size_t next_ = 0;  // chunks started so far
  std::vector<layout::Triangle> current_;
  bool complete_ = true;
};

}  // namespace ooc::prep
