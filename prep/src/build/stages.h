// The stages of `ooc-prep build` (build.cpp runs them in order): import, the geometry and
// light halves of the archive, and the view, which `ooc-prep view` (add_view.cpp) runs on its
// own against a finished archive. Each writes its chunks as it makes them and returns what the
// later stages and the --json summary need.
#pragma once

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <span>
#include <string>
#include <vector>

#include "ooc/format/archive.h"
#include "ooc/format/manifest.h"
#include "ooc/prep/build/archive_readback.h"
#include "ooc/prep/build/build_options.h"
#include "ooc/prep/geometry/geometry_chunks.h"
#include "ooc/prep/import/camera.h"
#include "ooc/prep/import/scene.h"
#include "ooc/prep/import/scene_analysis.h"
#include "ooc/prep/import/texture_store.h"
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
  GeometryStageResult built;        // chunk boxes, the top-level HLBVH, counts
  std::vector<ChunkEntry> entries;  // to read the chunks back for the VPL tracer
};

struct LightArchiveResult {
  LightStageResult built;           // the top-level tree, VPLs per chunk, statistics
  std::vector<ChunkEntry> entries;  // to read the chunk trees back
};

// What a view is made from, read back from the archive's scene half: the materials, the
// geometry chunks with their shading chunks, the top-level HLBVH, the light chunks and the
// top-level light tree. `ooc-prep build` reads it from the archive it is writing, `ooc-prep view`
// from the finished archive, so both make a view from the same bytes the same way.
struct ArchiveScene {
  std::vector<layout::Material> materials;
  std::vector<ChunkEntry> geometry;        // by geometry chunk id (= position)
  std::vector<ChunkEntry> shading;         // shading[c]: the shading chunk of geometry[c]
  std::vector<Bounds3> chunk_bounds;       // per geometry chunk
  std::vector<std::uint64_t> chunk_bytes;  // payload bytes per geometry chunk (PACKCHUNKINTOBLOCK)
  std::vector<layout::BvhNode> top_level;  // the HLBVH over the geometry chunks
  std::vector<ChunkEntry> lights;          // by light chunk id
  std::vector<std::uint32_t> light_roots;  // each light chunk tree's root
  std::vector<std::uint64_t> light_vpls;   // each light chunk's VPLs
  LightTree top_level_lights;              // over the light chunks
  TextureStore textures;                   // the texture chunks (empty without them)
};

// Reads the scene half of the archive whose index entries are `entries` through `chunks`.
// Throws Error(kUnsupported) naming the archive when a geometry chunk has no shading chunk (an
// archive written before format 1.3 cannot get new views: run ooc-prep build again), and
// kBadInput for chunks that are missing, do not decode or disagree with each other.
// `written`, where given, is the store the archive's texture chunks were written from (`ooc-prep
// build` holds it already): the scene shares its decoded images instead of decoding the chunks
// into a second copy of every texel.
ArchiveScene ReadArchiveScene(std::span<const ChunkEntry> entries, const WrittenChunkReader& chunks,
                              const std::string& archive_name, const TextureStore* written = nullptr);

// What --host-budget leaves the stages after the decoded textures, which stay in memory for the
// whole command (the view's samples and the light paths' bounces read them): the budget less
// their bytes, down to a quarter of it. Textures larger than the rest are held all the same,
// and a warning says that the command's memory then exceeds the budget, and by how much;
// `rest` names what works in the remainder ("the sorts and caches"). 0 bytes of textures: the
// whole budget, nothing logged.
std::uint64_t HostBudgetAfterTextures(std::uint64_t host_budget, const TextureStore& textures,
                                      const std::string& rest);

// The options that make one view, from `ooc-prep build` and `ooc-prep view` alike.
struct ViewParams {
  std::string name;
  Camera camera;
  std::uint32_t width = 0, height = 0, spp = 1;
  bool adaptive_spp = false;
  std::uint64_t seed = 1;  // the archive's: the pixel jitter and the light blocks' representatives
  std::uint32_t max_cut_size = kDefaultMaxCutSize;
  std::uint64_t device_budget = 0, block_bytes = 0;
  std::uint32_t min_split_samples = 1024, min_split_vpls = 1024;
  std::uint32_t initial_light_depth = 2;  // PartitionOptions::initial_light_depth
  // The floors were not given: the partition may raise them where the matrix outgrows the
  // graph's ids (PartitionMatrixRaisingFloors); split_floor_raises counts the doublings.
  bool raise_split_floors = false;
  std::uint32_t split_floor_raises = 0;
  std::uint64_t light_cache_bytes = 0;  // the light chunk cache's budget
  bool compact_light_blocks = true;     // EncodeCompactLightBlock (else EncodeLightTree)
  // Whether some material has a glossy lobe, so the samples keep their wo (the scene analysis'
  // effects.glossy).
  bool glossy = true;
};
// The view of `ooc-prep build`: its options with the resolved camera.
ViewParams BuildViewParams(const BuildOptions& o, const Camera& camera, bool glossy);
// Refuses (kBadArguments / kResourceLimit) what BuildOptions' checks refuse for a view.
void CheckViewParams(const ViewParams& p);

// The chunk ids a view's chunks get: the view chunk's, and the first light and mesh block's
// (0 for the first view of an archive; past every id in the archive for a view added to it).
struct ViewIds {
  std::uint64_t view_chunk = 0;
  std::uint64_t light_block_first = 0;
  std::uint64_t mesh_block_first = 0;
};

struct ViewStageResult {
  ManifestView manifest;  // the view's manifest entry (without its effects, which the caller sets)
  std::filesystem::path graph_path;
  PrimaryStats primary;
  PartitionResult partition;
  AnalysisInputs analysis;  // the view's part: emitter samples, submatrices with occluders
  std::uint64_t light_block_bytes = 0;
  std::uint64_t mesh_block_bytes = 0;
  // The device budget ooc-shade needs for this view at the least (footprint.h:
  // PromisedBudgetBytes of its largest vertex), at most --device-budget.
  std::uint64_t promised_budget_bytes = 0;
  // The split floors the partition used (raised from the given ones where it had to), and how
  // many doublings that took.
  std::uint32_t min_split_samples = 0, min_split_vpls = 0, split_floor_raises = 0;
  LightChunkCacheStats light_cache;
  std::uint64_t light_cache_budget = 0;
  double trace_s = 0;  // of the primary rays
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

// Algorithm 1 lines 2–9 of the paper: the geometry chunks with their SBVHs, each followed by its
// shading chunk (the triangles' shading attributes, triangle_shading.h), streamed into the
// archive as they are built, then the top-level HLBVH.
GeometryArchiveResult GeometryStage(const BuildOptions& o, const Scene& scene,
                                    const std::filesystem::path& temp, ArchiveWriter& writer);

// Algorithm 1 lines 11–18: the VPLs, traced against the geometry chunks read back from the
// archive one at a time (`geometry_entries`; no scene-wide acceleration structure), their
// light chunks streamed into the archive, then the top-level light tree. Only each chunk
// tree's root and index entry stay in memory.
LightArchiveResult LightStage(const BuildOptions& o, const Scene& scene, const WrittenChunkReader& readback,
                              std::vector<ChunkEntry> geometry_entries, const Bounds3& scene_bounds,
                              const std::filesystem::path& temp, ArchiveWriter& writer);

// Algorithm 1 lines 20–24 for one view, the same code for `ooc-prep build` and `ooc-prep
// view`: the surface samples (primary rays against the geometry chunks read back through
// `chunks` one at a time), CLUSTERSURFACESSAMPLES, PARTITIONMATRIX, PACKCHUNKINTOBLOCK with its
// light and mesh blocks, the view chunk (ids from `ids`) and the graph file at `graph_path`.
// Times its steps on `timer`.
ViewStageResult ViewStage(const ViewParams& params, const ArchiveScene& scene,
                          const WrittenChunkReader& chunks, const ViewIds& ids,
                          const std::filesystem::path& graph_path, StepTimer& timer, ArchiveWriter& writer);

// The manifest entry's per-view options ("prep"), which `ooc-prep view` defaults to.
ManifestViewPrep ViewPrepOf(const ViewParams& params);

// The --json summary's part for one view, the same in `ooc-prep build` and `ooc-prep view`:
// "view" (the manifest entry, the primary rays, emitter hits, refined pixels), "partition",
// "blocks" and time_s.primary_rays; and the light chunk cache's record.
void AddViewSummary(bool adaptive_spp, const ViewStageResult& view, nlohmann::json& summary);
nlohmann::json ViewCacheJson(const ViewStageResult& view);

}  // namespace ooc::prep
