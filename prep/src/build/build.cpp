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
  CheckViewParams(BuildViewParams(o, Camera{}, false));  // the camera is checked when it is resolved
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

// The options the stages after the import run under: the sorts, the light chunk cache and the
// path wavefront share what the decoded textures leave of --host-budget (HostBudgetAfterTextures).
// The build holds the textures once: the view stage shares the imported images.
BuildOptions BudgetAfterTextures(const BuildOptions& o, const TextureStore& textures) {
  BuildOptions out = o;
  out.host_budget = HostBudgetAfterTextures(o.host_budget, textures, "the sorts and caches");
  return out;
}

// Which effects the scene calls for (the manifest's "effects"); shade picks its kernels from it.
nlohmann::json AnalyzeEffects(const BuildOptions& o, const Scene& scene, const VplStats& vpls,
                              const ViewStageResult& view) {
  AnalysisInputs analysis = view.analysis;
  analysis.bounces = o.bounces;
  for (std::size_t b = 0; b < vpls.vpls_per_bounce.size(); ++b)
    (b == 0 ? analysis.direct_vpls : analysis.bounce_vpls) += vpls.vpls_per_bounce[b];
  return AnalyzeScene(scene, analysis);
}

// The manifest (format/manifest.h): what was imported, the view's entry and the effects.
Manifest MakeManifest(const BuildOptions& o, const Scene& scene, const VplStats& vpls,
                      const ManifestView& view, const nlohmann::json& effects) {
  Manifest m;
  m.generator = std::string("ooc-prep ") + OOC_VERSION_STRING;
  m.scene.source = o.input.filename().string();
  std::error_code ec;
  const fs::path source = fs::absolute(o.input, ec);
  if (!ec) m.scene.source_path = source.lexically_normal().string();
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
                const LightArchiveResult& lights, const ViewStageResult& view, const nlohmann::json& effects,
                std::uint64_t texture_held_bytes, nlohmann::json& summary) {
  summary["archive"] = o.output.string();
  summary["graph"] = view.graph_path.string();
  summary["archive_bytes"] = fs::file_size(o.output);
  summary["geometry"] = {{"triangles", input.scene.triangle_count()},
                         {"chunks", geometry.built.chunk_bounds.size()},
                         {"references", geometry.built.references},
                         {"sort_runs", geometry.built.sort_runs}};
  const VplStats& vpls = lights.built.stats;
  summary["lights"] = {{"vpls", vpls.vpls},
                       {"chunks", lights.entries.size()},
                       {"paths", vpls.paths},
                       {"trace_passes", vpls.passes},
                       {"trace_chunk_loads", vpls.chunks_loaded},
                       {"vpls_per_bounce", vpls.vpls_per_bounce},
                       {"sort_runs", lights.built.sort_runs}};
  summary["lights"]["cache"] = ViewCacheJson(view);
  summary["effects"] = effects;
  AddViewSummary(o.adaptive_spp, view, summary);
  const TextureStore& textures = input.scene.textures;
  summary["textures"] = {{"images", textures.image_count()},
                         {"bindings", textures.bindings().size()},
                         {"decoded_bytes", textures.bytes()},
                         {"held_bytes", texture_held_bytes},
                         {"textured_samples", view.primary.textured_samples},
                         {"sort_budget_bytes", o.host_budget}};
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
  // From here on with the scene file's film size and integrator depth where no flag set them, and
  // the sorts' share of --host-budget what the decoded textures leave of it.
  const BuildOptions o = BudgetAfterTextures(WithSceneSettings(options, input.scene), input.scene.textures);
  CheckDiskSpace(o, input.scene.triangle_count());
  ArchiveWriter writer = ArchiveWriter::Create(o.output);
  const std::vector<layout::Material>& materials = input.scene.materials;
  writer.AddChunk(ChunkKind::kMaterials, 0, EncodeMaterials(materials), materials.size());
  // The textures beside the materials: the archive alone gives the albedo of a new view's samples.
  WriteTextureChunks(input.scene.textures, writer);

  timer.Step("geometry");
  GeometryArchiveResult geometry = GeometryStage(o, input.scene, temp.path(), writer);

  timer.Step("lights");
  const WrittenChunkReader readback(writer.temp_path());
  const LightArchiveResult lights = LightStage(o, input.scene, readback, geometry.entries,
                                               geometry.built.scene_bounds, temp.path(), writer);

  // The view from what the archive holds, exactly as `ooc-prep view` makes one (add_view.cpp).
  // (With the imported textures, whose chunks the archive now holds: one copy of the texels.)
  const ArchiveScene archive_scene =
      ReadArchiveScene(writer.entries(), readback, o.output.string(), &input.scene.textures);
  const std::uint64_t texture_held_bytes =
      DistinctTextureBytes({&input.scene.textures, &archive_scene.textures});
  const ViewParams params = BuildViewParams(o, input.camera, GlossyMaterialCount(input.scene) > 0);
  ViewStageResult view =
      ViewStage(params, archive_scene, readback, ViewIds{}, GraphPathFor(o.output, o.view), timer, writer);
  const nlohmann::json effects = AnalyzeEffects(o, input.scene, lights.built.stats, view);
  view.manifest.effects = effects;

  timer.Step("write");
  const Manifest manifest = MakeManifest(o, input.scene, lights.built.stats, view.manifest, effects);
  writer.AddChunk(ChunkKind::kManifest, 0, EncodeManifest(manifest), 1);
  writer.Finish();
  timer.Stop();

  AddSummary(o, input, geometry, lights, view, effects, texture_held_bytes, summary);
  summary["time_s"]["total"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  LogInfo("wrote " + o.output.string() + " (" + FormatBytes(summary["archive_bytes"]) + ") and " +
          view.graph_path.string() + ": " + std::to_string(view.manifest.submatrices) + " submatrices, " +
          std::to_string(view.manifest.mesh_blocks) + " mesh blocks, " +
          std::to_string(view.manifest.vertices) + " graph vertices");
  return summary;
}

}  // namespace ooc::prep
