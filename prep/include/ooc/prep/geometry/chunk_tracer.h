// Closest-hit ray tracing against the two-level geometry one chunk at a time: the top level is
// each geometry chunk's box, the low level the chunk's SBVH. A batch of rays keeps its closest
// hit per ray while each chunk is in memory, so neither the view's primary rays
// (primary_visibility.h) nor the light paths of VPL generation (vpl_generation.h, as
// wavefronts: all paths of one bounce form one batch) need an acceleration structure over the
// whole scene.
#pragma once

#include <cstddef>
#include <cstdint>
#include <glm/vec3.hpp>
#include <memory>
#include <span>
#include <vector>

#include "ooc/format/chunks.h"
#include "ooc/format/layout.h"

namespace ooc::prep {

// The closest hit of one ray so far: distance, the scene triangle (Triangle::prim_id) and the
// barycentrics of its v1 and v2.
struct ClosestHit {
  float t = 3.4e38f;
  std::uint32_t prim = layout::kInvalidIndex;
  float u = 0, v = 0;
  bool hit() const { return prim != layout::kInvalidIndex; }
};

// Updates hits[i] for ray i (origin origins[i], or origins[0] for every ray when origins has one
// element; direction dirs[i], need not be unit) with its closest intersection in `chunk` at
// t in (0, hits[i].t), both faces; equal distances go to the lower prim id, so the result is
// independent of the order chunks are traced in and of `threads`. Rays whose box test against
// the chunk's bounds fails are skipped. Returns true when some ray entered the chunk's box.
// Preconditions: hits.size() == dirs.size(); the chunk passed DecodeGeometryChunk's checks (or
// came from ConstructSbvh). threads 0 = hardware concurrency (at most 8). `updated`, where not
// empty (one entry per ray), gets 1 for each ray whose hit this chunk changed (others are left
// as they are). `subset`, where not empty, lists the rays to trace (indices into dirs, each at
// most once); the others are left as they are.
bool TraceChunkClosestHits(const GeometryChunk& chunk, std::span<const glm::vec3> origins,
                           std::span<const glm::vec3> dirs, std::span<ClosestHit> hits, unsigned threads = 0,
                           std::span<std::uint8_t> updated = {}, std::span<const std::uint32_t> subset = {});

// True when some ray of the batch (as above) would enter a box before its current closest hit:
// lets a pass skip reading a chunk that no ray reaches.
bool AnyRayEntersBox(const Bounds3& box, std::span<const glm::vec3> origins, std::span<const glm::vec3> dirs,
                     std::span<const ClosestHit> hits);

// Where the geometry chunks come from for a pass of a chunk-by-chunk tracer. Load may be called
// from one thread at a time; the chunk is owned by the caller.
class GeometryChunkSource {
 public:
  virtual ~GeometryChunkSource() = default;
  virtual std::size_t chunk_count() const = 0;
  virtual Bounds3 ChunkBounds(std::size_t c) const = 0;
  // Precondition: c < chunk_count(). Errors (I/O, decoding) propagate as ooc::Error.
  virtual GeometryChunk Load(std::size_t c) const = 0;
  // Host bytes a Load may take at its peak (0 when the chunks are in memory already).
  virtual std::uint64_t LoadBytes() const { return 0; }
};

// Chunks held in memory (tests, and GenerateVpls without an archive).
class InMemoryGeometryChunks final : public GeometryChunkSource {
 public:
  explicit InMemoryGeometryChunks(std::vector<GeometryChunk> chunks) : chunks_(std::move(chunks)) {}
  std::size_t chunk_count() const override { return chunks_.size(); }
  Bounds3 ChunkBounds(std::size_t c) const override { return chunks_[c].bounds; }
  GeometryChunk Load(std::size_t c) const override { return chunks_[c]; }

 private:
  std::vector<GeometryChunk> chunks_;
};

// Host bytes per ray that TraceClosestHits takes beside the caller's arrays (its copy of the
// rays, in the order of the chunk tree's visits, and a chunk's ray list).
constexpr std::size_t kTraceBytesPerRay = 36;

// One pass of a wavefront: closest hits of every ray against every chunk of `geometry`, each
// chunk loaded once (and skipped when no ray reaches its box). A pass of at least 2^18 rays
// loads the next chunk of its visit order on another thread while it traces one (so up to two
// chunks are in memory, and Load runs beside the tracing, one load at a time); such a pass may
// load a chunk that no ray reaches, which its count includes. hits is reset first. The chunks
// are visited through a binary tree over their boxes (the two-level geometry's top level), and
// each gets only the rays that enter every box above it before their closest hit so far, so a
// pass costs the rays times the boxes each crosses, not the rays times all chunks. The hits are
// those of tracing every ray against every chunk (TraceChunkClosestHits does not depend on the
// order). Returns the chunks loaded.
std::size_t TraceClosestHits(const GeometryChunkSource& geometry, std::span<const glm::vec3> origins,
                             std::span<const glm::vec3> dirs, std::span<ClosestHit> hits,
                             unsigned threads = 0);

}  // namespace ooc::prep
