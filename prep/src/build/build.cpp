// `ooc-prep build`: OUTOFCOREDATAPREPARATION (Algorithm 1 of the paper) end to end, as a
// sequence of stages (stages.h): import, the geometry and light halves of the archive, the
// view (samples, PARTITIONMATRIX, PACKCHUNKINTOBLOCK, the graph file) and the manifest.
#include "ooc/prep/build/build.h"

#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <string>
#include <vector>

#include "ooc/format/archive.h"
#include "ooc/format/chunks.h"
#include "ooc/format/error.h"
#include "ooc/format/log.h"
#include "ooc/format/manifest.h"
#include "ooc/format/open_beneath.h"
#include "ooc/format/units.h"
#include "ooc/format/version.h"
#include "ooc/prep/build/archive_readback.h"
#include "ooc/prep/import/scene_analysis.h"
#include "ooc/prep/view/light_chunk_cache.h"
#include "stages.h"

namespace ooc::prep {
namespace {

namespace fs = std::filesystem;

// A scratch directory beside the output for the external sorts; removed on every exit path.
class TempDir {
 public:
  explicit TempDir(const fs::path& output) {
    path_ = PathFor(output);
    std::error_code ec;
    fs::create_directories(path_, ec);
    if (ec) ThrowWriteFailure(path_.string() + ": cannot create the sort directory: " + ec.message());
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  const fs::path& path() const { return path_; }
  static fs::path PathFor(const fs::path& output) {
    fs::path p = output;
    p += ".sort-tmp-" + std::to_string(::getpid());
    return p;
  }

 private:
  fs::path path_;
};

// The most VPLs an archive holds: the light trees count and index their VPLs in 32 bits
// (docs/format.md §1.9), and every VPL costs sort runs and archive bytes before any limit
// would be met downstream.
constexpr std::uint64_t kMaxVpls = 0xffffffffu;

void CheckOptions(const BuildOptions& o) {
  if (o.vpls == 0) ThrowBadArguments("--vpls must be at least 1");
  if (o.vpls > kMaxVpls)
    ThrowResourceLimit(
        "--vpls: " + (o.vpls == UINT64_MAX ? std::string("the count") : std::to_string(o.vpls)) +
        " is more VPLs than an archive holds (at most " + std::to_string(kMaxVpls) + ")");
  if (o.view.empty() || o.view.find_first_of("/\\ \t") != std::string::npos)
    ThrowBadArguments("--view: '" + o.view + "' must be a non-empty name without slashes or spaces");
  if (o.spp == 0) ThrowBadArguments("--spp must be at least 1");
  if (std::uint64_t(o.width) * o.height * (o.spp + (o.adaptive_spp ? 1 : 0)) >= (1ull << 32))
    ThrowResourceLimit("--resolution × --spp gives 2^32 or more samples; lower one of them");
  if (o.max_cut_size == 0 || o.max_cut_size > kMaxCutSizeLimit)
    ThrowBadArguments("--max-cut must be between 1 and " + std::to_string(kMaxCutSizeLimit));
  if (o.block_bytes == 0) ThrowBadArguments("--block-bytes must be positive");
  if (o.device_budget == 0) ThrowBadArguments("--device-budget must be positive");
  const fs::path parent = o.output.has_parent_path() ? o.output.parent_path() : fs::path(".");
  if (!fs::is_directory(parent))
    ThrowWriteFailure(o.output.string() + ": directory " + parent.string() + " does not exist");
  CheckRegularOutput(o.output, "archive");
  CheckRegularOutput(GraphPathFor(o.output, o.view), "graph file");
}

// Refuses, before the sorts and the archive write anything, a build the output's file system
// cannot hold. Lower bounds: the archive keeps each triangle (76 B in its geometry chunk) and
// each VPL (a 48-byte leaf: position, normal, energy, bounce, index); the sorts may write a
// run of every triangle (76 B) and VPL (40 B) beside it. The import's triangle scratch file is
// already written, so the free space counts it.
void CheckDiskSpace(const BuildOptions& o, std::uint64_t triangles) {
  const std::uint64_t archive = triangles * 76 + o.vpls * 48;
  const std::uint64_t temporary = triangles * 76 + o.vpls * 40;
  const fs::path parent = o.output.has_parent_path() ? o.output.parent_path() : fs::path(".");
  std::error_code ec;
  const fs::space_info space = fs::space(parent, ec);
  if (!ec && archive + temporary > space.available)
    ThrowResourceLimit(o.output.string() + ": the archive needs at least " + FormatBytes(archive) +
                       " and its temporary files " + FormatBytes(temporary) + ", but " + parent.string() +
                       " has " + FormatBytes(space.available) + " free");
}

std::uint64_t LightCacheBytes(const BuildOptions& o) {
  if (o.light_cache_bytes) return o.light_cache_bytes;
  return std::uint64_t(double(o.host_budget) * kLightCacheBudgetFraction);
}

// Which effects the scene calls for (the manifest's "effects"); shade picks its kernels from it.
nlohmann::json AnalyzeEffects(const BuildOptions& o, const Scene& scene, const VplStats& vpls,
                              const ViewStageResult& view) {
  AnalysisInputs analysis;
  analysis.bounces = o.bounces;
  for (std::size_t b = 0; b < vpls.vpls_per_bounce.size(); ++b)
    (b == 0 ? analysis.direct_vpls : analysis.bounce_vpls) += vpls.vpls_per_bounce[b];
  analysis.emitter_samples = view.primary.emitter_hits;
  analysis.submatrices = view.partition.submatrices.size();
  for (const Submatrix& m : view.partition.submatrices)
    for (std::uint64_t w : m.potential_mesh_chunks)
      if (w) {
        ++analysis.submatrices_with_occluders;
        break;
      }
  return AnalyzeScene(scene, analysis);
}

// The manifest (format/manifest.h): what was imported, the view's entry and the effects.
Manifest MakeManifest(const BuildOptions& o, const Scene& scene, const VplStats& vpls,
                      const ManifestView& view, const nlohmann::json& effects) {
  Manifest m;
  m.generator = std::string("ooc-prep ") + OOC_VERSION_STRING;
  m.scene.source = o.input.filename().string();
  m.scene.triangles = scene.triangle_count();
  m.scene.materials = scene.materials.size();
  m.scene.punctual_lights = scene.lights.size();
  m.scene.vpls = vpls.vpls;
  m.scene.bounces = o.bounces;
  m.scene.seed = o.seed;
  m.scene.dropped_triangles = scene.stats.dropped();
  m.views = {view};
  m.effects = effects;
  return m;
}

// The --json summary beside the step times already in it: counts, bytes and cache statistics.
void AddSummary(const BuildOptions& o, const ImportStageResult& input, const GeometryArchiveResult& geometry,
                const LightArchiveResult& lights, const LightChunkCache& light_chunks,
                const ViewStageResult& view, const nlohmann::json& effects, nlohmann::json& summary) {
  summary["archive"] = o.output.string();
  summary["graph"] = view.graph_path.string();
  summary["archive_bytes"] = fs::file_size(o.output);
  summary["geometry"] = {{"triangles", input.scene.triangle_count()},
                         {"chunks", geometry.built.chunk_bounds.size()},
                         {"references", geometry.built.references},
                         {"sort_runs", geometry.built.sort_runs}};
  const VplStats& vpls = lights.built.stats;
  summary["lights"] = {{"vpls", vpls.vpls},
                       {"chunks", light_chunks.chunk_count()},
                       {"paths", vpls.paths},
                       {"trace_passes", vpls.passes},
                       {"trace_chunk_loads", vpls.chunks_loaded},
                       {"vpls_per_bounce", vpls.vpls_per_bounce},
                       {"sort_runs", lights.built.sort_runs}};
  const LightChunkCacheStats cache = light_chunks.stats();
  summary["lights"]["cache"] = {{"budget_bytes", light_chunks.budget_bytes()},
                                {"loads", cache.loads},
                                {"hits", cache.hits},
                                {"evictions", cache.evictions},
                                {"peak_bytes", cache.peak_bytes}};
  summary["view"] = ManifestViewJson(view.manifest);
  summary["effects"] = effects;
  summary["view"]["primary_rays"] = view.primary.rays;
  summary["view"]["emitter_hits"] = view.primary.emitter_hits;
  if (o.adaptive_spp) summary["view"]["refined_pixels"] = view.primary.refined_pixels;
  const PartitionStats& partition = view.partition.stats;
  summary["partition"] = {{"pairs_processed", partition.pairs_processed},
                          {"batches", partition.batches},
                          {"budget_splits", partition.budget_splits},
                          {"max_footprint_bytes", partition.max_footprint_bytes}};
  summary["blocks"] = {{"light_block_bytes", view.light_block_bytes},
                       {"mesh_block_bytes", view.mesh_block_bytes}};
  summary["time_s"]["primary_rays"] = geometry.trace_s;
}

}  // namespace

std::vector<fs::path> BuildTemporaries(const BuildOptions& o) {
  // The names ArchiveWriter::Create and WriteGraphFile give their temporaries (format/).
  const std::string pid = std::to_string(::getpid());
  fs::path archive = o.output, graph = GraphPathFor(o.output, o.view);
  archive += ".tmp-" + pid;
  graph += ".tmp-" + pid;
  return {archive, graph, TempDir::PathFor(o.output)};
}

nlohmann::json Build(const BuildOptions& options) {
  CheckOptions(options);
  const auto t0 = std::chrono::steady_clock::now();
  nlohmann::json summary;
  StepTimer timer(summary["time_s"]);
  TempDir temp(options.output);

  // The scene, then the archive, which starts with the materials.
  timer.Step("import");
  const ImportStageResult input = ImportStage(options, temp.path());
  // From here on with the scene file's film size and integrator depth where no flag set them.
  const BuildOptions o = WithSceneSettings(options, input.scene);
  CheckDiskSpace(o, input.scene.triangle_count());
  ArchiveWriter writer = ArchiveWriter::Create(o.output);
  const std::vector<layout::Material>& materials = input.scene.materials;
  writer.AddChunk(ChunkKind::kMaterials, 0, EncodeMaterials(materials), materials.size());
  // The view's primary rays are traced during the geometry stage, chunk by chunk.
  PrimaryVisibility primary_visibility(input.camera, o.width, o.height, {o.spp, o.adaptive_spp, o.seed});

  timer.Step("geometry");
  GeometryArchiveResult geometry = GeometryStage(o, input.scene, temp.path(), primary_visibility, writer);

  timer.Step("lights");
  const WrittenChunkReader readback(writer.temp_path());
  const LightArchiveResult lights = LightStage(o, input.scene, readback, std::move(geometry.entries),
                                               geometry.built.scene_bounds, temp.path(), writer);
  // PARTITIONMATRIX and the light blocks read the chunk trees back from the archive.
  const LightChunkCache light_chunks(
      lights.roots, lights.built.chunk_vpls, LightCacheBytes(o), [&](std::uint32_t c) {
        return DecodeLightTree(readback.Read(lights.entries[c]), readback.Where(lights.entries[c]));
      });

  const ViewStageResult view =
      ViewStage(o, input, primary_visibility, geometry, lights.built.top_level, light_chunks, timer, writer);
  const nlohmann::json effects = AnalyzeEffects(o, input.scene, lights.built.stats, view);

  timer.Step("write");
  const Manifest manifest = MakeManifest(o, input.scene, lights.built.stats, view.manifest, effects);
  writer.AddChunk(ChunkKind::kManifest, 0, EncodeManifest(manifest), 1);
  writer.Finish();
  timer.Stop();

  AddSummary(o, input, geometry, lights, light_chunks, view, effects, summary);
  summary["time_s"]["total"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  LogInfo("wrote " + o.output.string() + " (" + FormatBytes(summary["archive_bytes"]) + ") and " +
          view.graph_path.string() + ": " + std::to_string(view.manifest.submatrices) + " submatrices, " +
          std::to_string(view.manifest.mesh_blocks) + " mesh blocks, " +
          std::to_string(view.manifest.vertices) + " graph vertices");
  return summary;
}

}  // namespace ooc::prep
