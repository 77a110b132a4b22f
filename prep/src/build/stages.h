// The stages of `ooc-prep build` (build.cpp runs them in order): import, the geometry and
// light halves of the archive, and the view. Each writes its chunks as it makes them and
// returns what the later stages and the --json summary need.
#pragma once

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "ooc/format/archive.h"
#include "ooc/format/manifest.h"
#include "ooc/prep/build/archive_readback.h"
#include "ooc/prep/build/build_options.h"
#include "ooc/prep/geometry/geometry_chunks.h"
#include "ooc/prep/import/camera.h"
#include "ooc/prep/import/scene.h"
#include "ooc/prep/lights/light_chunks.h"
#include "ooc/prep/view/light_chunk_cache.h"
#include "ooc/prep/view/partition.h"
#include "ooc/prep/view/primary_visibility.h"

namespace ooc::prep {

// Seconds per step for the --json summary.
class StepTimer {
 public:
  explicit StepTimer(nlohmann::json& out) : out_(out) {}
  void Step(const std::string& name);
  void Stop();

 private:
  nlohmann::json& out_;
  std::string name_;
  std::chrono::steady_clock::time_point start_;
};

struct ImportStageResult {
  Scene scene;
  Camera camera;  // the scene's camera with the camera flags applied
};

struct GeometryArchiveResult {
  GeometryStageResult built;               // chunk boxes, the top-level HLBVH, counts
  std::vector<std::uint64_t> chunk_bytes;  // payload bytes per chunk, for PACKCHUNKINTOBLOCK
  std::vector<ChunkEntry> entries;         // to read the chunks back for the VPL tracer
  double trace_s = 0;                      // of the primary rays traced chunk by chunk
};

struct LightArchiveResult {
  LightStageResult built;            // the top-level tree, VPLs per chunk, statistics
  std::vector<ChunkEntry> entries;   // to read the chunk trees back
  std::vector<std::uint32_t> roots;  // each chunk tree's root
};

struct ViewStageResult {
  ManifestView manifest;  // the view's manifest entry
  std::filesystem::path graph_path;
  PrimaryStats primary;
  PartitionResult partition;
  std::uint64_t light_block_bytes = 0;
  std::uint64_t mesh_block_bytes = 0;
};

// Imports o.input; the triangles are streamed to a file in `temp` (scene.h) unless
// o.stream_import is off, so they are never all in memory, only the sort's budget of them.
// The graph file of `view` beside `archive`: ARCHIVE.VIEW.oocg.
std::filesystem::path GraphPathFor(const std::filesystem::path& archive, const std::string& view);

ImportStageResult ImportStage(const BuildOptions& o, const std::filesystem::path& temp);

// `o` with the render settings the scene file carries (Scene::resolution, Scene::bounces: a
// Mitsuba XML's film size and integrator depth) where no flag set them. Throws kResourceLimit when
// the scene's resolution times --spp gives 2^32 or more samples.
BuildOptions WithSceneSettings(const BuildOptions& o, const Scene& scene);

// Algorithm 1 lines 2–9 of the paper: the geometry chunks with their SBVHs, streamed into the
// archive as they are built, then the top-level HLBVH. The view's primary rays are traced
// against each chunk while it is in memory.
GeometryArchiveResult GeometryStage(const BuildOptions& o, const Scene& scene,
                                    const std::filesystem::path& temp, PrimaryVisibility& primary_visibility,
                                    ArchiveWriter& writer);

// Algorithm 1 lines 11–18: the VPLs, traced against the geometry chunks read back from the
// archive one at a time (`geometry_entries`; no scene-wide acceleration structure), their
// light chunks streamed into the archive, then the top-level light tree. Only each chunk
// tree's root and index entry stay in memory.
LightArchiveResult LightStage(const BuildOptions& o, const Scene& scene, const WrittenChunkReader& readback,
                              std::vector<ChunkEntry> geometry_entries, const Bounds3& scene_bounds,
                              const std::filesystem::path& temp, ArchiveWriter& writer);

// Algorithm 1 lines 20–24 for the view o.view: the surface samples, CLUSTERSURFACESSAMPLES,
// PARTITIONMATRIX, PACKCHUNKINTOBLOCK with its light and mesh blocks, the view chunk and the
// graph file beside the archive. Times its steps on `timer`.
ViewStageResult ViewStage(const BuildOptions& o, const ImportStageResult& input,
                          PrimaryVisibility& primary_visibility, const GeometryArchiveResult& geometry,
                          const LightTree& top_level, const LightChunkCache& light_chunks, StepTimer& timer,
                          ArchiveWriter& writer);

}  // namespace ooc::prep
