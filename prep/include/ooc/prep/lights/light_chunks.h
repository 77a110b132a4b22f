// The light half of Algorithm 1 of the paper (lines 11–18): OUTOFCORESORTVPL, then READCHUNK /
// CONSTRUCTKDTREE / CREATEANDSTREAMOUTCHUNK per VPL chunk, then CONSTRUCTHIGHLEVELKDTREE over
// the chunks' roots.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <vector>

#include "ooc/format/chunks.h"
#include "ooc/prep/geometry/chunk_tracer.h"
#include "ooc/prep/import/scene.h"
#include "ooc/prep/lights/light_tree.h"
#include "ooc/prep/lights/vpl_generation.h"

namespace ooc::prep {

struct LightStageResult {
  std::vector<Bounds3> chunk_bounds;               // per chunk, in stream order
  std::vector<std::uint64_t> chunk_vpls;           // VPLs per chunk
  std::vector<LightChunkSummary> chunk_summaries;  // each chunk tree's root
  LightTree top_level;                             // kLightTreeTopLevel over the chunks
  VplStats stats;                                  // of the VPL generation
  Bounds3 morton_bounds;                           // the box the Morton codes quantise in
  std::uint64_t sort_runs = 0;                     // runs the external sort spilled (0 = in memory)
};

// Runs the light stage: GenerateVpls streams the VPLs into an ExternalSorter keyed by the
// 64-bit Morton code of their position (OUTOFCORESORTVPL) quantised in scene_bounds extended by
// every VPL position the scene can produce (VplPositionBounds); READCHUNK cuts the sorted stream
// into ceil(total / chunk_vpls) chunks whose sizes differ by at most one; each gets its
// CONSTRUCTKDTREE (with leaf_bounce: the sort carries each VPL's bounce beside it), is handed to
// stream_out(chunk_index, tree) (CREATEANDSTREAMOUTCHUNK; chunk indices 0, 1, ... in order) and dropped,
// keeping only its root summary; finally CONSTRUCTHIGHLEVELKDTREE over the summaries. A scene without
// emitters gives no chunk and an empty top-level tree.
//
// Memory: the sorter holds at most host_budget bytes; besides it up to hardware threads + 1 chunks
// (chunk_vpls × 40 B, VPLs and bounces, each with its tree, about 3× that: the trees are built on
// worker threads and streamed out in chunk order) are in memory at a time, and the VPL generation's
// own chunks (built in memory from the scene by this overload; see the next one for the out-of-core
// one). temp_dir must exist (sort runs go there and are removed). Throws Error(kBadArguments) for
// chunk_vpls of 0 or above 2^31 - 1, Error(kResourceLimit) for a host budget below the sorter's
// minimum, Error(kWriteFailure) for temporary-file failures, and whatever GenerateVpls or
// stream_out throw.
LightStageResult BuildLightChunks(
    const Scene& scene, const VplGenerationParams& generation, const Bounds3& scene_bounds,
    std::uint64_t chunk_vpls, std::uint64_t host_budget, const std::filesystem::path& temp_dir,
    const std::function<void(std::uint32_t chunk_index, const LightTree&)>& stream_out);

// The fraction of host_budget the VPL tracer's wave of paths in flight takes at the least
// (VplGenerationParams::wave_bytes), and at the most: VplWaveBytes gives the wave what the VPL
// sort will not need (every VPL in memory) and the geometry chunks being traced leave, within
// these bounds. The VPL sort gets host_budget less the wave and geometry.LoadBytes() (the
// geometry chunks being traced and loaded), but never less than its minimum. Each wave costs a
// pass over the geometry chunks per bounce, so fewer, larger waves read the chunks fewer times;
// the VPLs do not depend on the wave size (each path's numbers depend on its index only), and
// their order in the sort does not either but for VPLs of different bounces with the same
// Morton code (ties go by the order they came in: path order within a bounce, whatever the
// waves, but a wave deposits all its paths' bounce b before their bounce b + 1).
inline constexpr double kVplWaveBudgetFraction = 0.125;
inline constexpr double kVplWaveBudgetMaxFraction = 0.5;
std::uint64_t VplWaveBytes(std::uint64_t host_budget, std::uint64_t vpl_count, std::uint64_t load_bytes);

// The same, with the light paths traced against `geometry` (the geometry chunks already
// streamed out, read back one at a time: no scene-wide acceleration structure)
// instead of chunks built in memory from the scene's triangles. `geometry` must hold the scene's
// triangles (prim_id indexing Scene::triangle()).
LightStageResult BuildLightChunks(
    const Scene& scene, const GeometryChunkSource& geometry, const VplGenerationParams& generation,
    const Bounds3& scene_bounds, std::uint64_t chunk_vpls, std::uint64_t host_budget,
    const std::filesystem::path& temp_dir,
    const std::function<void(std::uint32_t chunk_index, const LightTree&)>& stream_out);

}  // namespace ooc::prep
