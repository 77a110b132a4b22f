// OUTOFCOREDATAPREPARATION (seed Algorithm 1) end to end: import, the geometry and light halves
// (each streaming its chunks into the archive as they are built), the view's surface samples,
// CLUSTERSURFACESSAMPLES, PARTITIONMATRIX, PACKCHUNKINTOBLOCK and the graph file.
#include "ooc/prep/build/build.h"

#include <unistd.h>

#include <chrono>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "ooc/format/archive.h"
#include "ooc/format/chunks.h"
#include "ooc/format/error.h"
#include "ooc/format/footprint.h"
#include "ooc/format/graph.h"
#include "ooc/format/log.h"
#include "ooc/format/manifest.h"
#include "ooc/format/units.h"
#include "ooc/format/version.h"
#include "ooc/format/view_chunk.h"
#include "ooc/prep/build/archive_readback.h"
#include "ooc/prep/geometry/geometry_chunks.h"
#include "ooc/prep/view/light_chunk_cache.h"
#include "ooc/prep/view/light_blocks.h"
#include "ooc/prep/lights/light_chunks.h"
#include "ooc/prep/view/pack.h"
#include "ooc/prep/view/partition.h"
#include "ooc/prep/view/primary_visibility.h"
#include "ooc/prep/view/sample_tree.h"
#include "ooc/prep/import/scene.h"
#include "ooc/prep/import/scene_analysis.h"

namespace ooc::prep {
namespace {

namespace fs = std::filesystem;

// Seconds per step for the --json summary.
class StepTimer {
 public:
  explicit StepTimer(nlohmann::json& out) : out_(out) {}
  void Step(const std::string& name) {
    Stop();
    name_ = name;
    start_ = std::chrono::steady_clock::now();
    LogDebug("step: " + name);
  }
  void Stop() {
    if (name_.empty()) return;
    out_[name_] = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    name_.clear();
  }

 private:
  nlohmann::json& out_;
  std::string name_;
  std::chrono::steady_clock::time_point start_;
};

// A scratch directory beside the output for the external sorts; removed on every exit path.
class TempDir {
 public:
  explicit TempDir(const fs::path& output) {
    path_ = output;
    path_ += ".sort-tmp-" + std::to_string(::getpid());
    std::error_code ec;
    fs::create_directories(path_, ec);
    if (ec) ThrowWriteFailure(path_.string() + ": cannot create the sort directory: " + ec.message());
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

fs::path GraphPathFor(const fs::path& archive, const std::string& view) {
  fs::path p = archive;
  p += "." + view + ".oocg";
  return p;
}

void CheckOptions(const BuildOptions& o) {
  if (o.view.empty() || o.view.find_first_of("/\\ \t") != std::string::npos)
    ThrowBadArguments("--view: '" + o.view + "' must be a non-empty name without slashes or spaces");
  if (o.spp == 0) ThrowBadArguments("--spp must be at least 1");
  if (std::uint64_t(o.width) * o.height * o.spp >= (1ull << 32))
    ThrowResourceLimit("--resolution × --spp gives 2^32 or more samples; lower one of them");
  if (o.block_bytes == 0) ThrowBadArguments("--block-bytes must be positive");
  if (o.device_budget == 0) ThrowBadArguments("--device-budget must be positive");
}

}  // namespace

nlohmann::json Build(const BuildOptions& o) {
  CheckOptions(o);
  nlohmann::json summary;
  nlohmann::json& seconds = summary["time_s"];
  StepTimer timer(seconds);
  const auto t0 = std::chrono::steady_clock::now();

  const fs::path parent = o.output.has_parent_path() ? o.output.parent_path() : fs::path(".");
  if (!fs::is_directory(parent)) ThrowWriteFailure(o.output.string() + ": directory " + parent.string() + " does not exist");
  TempDir temp(o.output);

  // The import streams the triangles to a file in the scratch directory (issue 3): the scene's
  // triangles are never all in memory, only the sort's budget of them (scene.h).
  timer.Step("import");
  Scene scene = o.stream_import ? ImportSceneStreamed(o.input, temp.path() / "triangles.bin") : ImportScene(o.input);
  const Camera camera = ResolveCamera(scene.camera, o.camera);
  LogInfo("imported " + o.input.string() + ": " + std::to_string(scene.triangle_count()) + " triangles, " +
          std::to_string(scene.materials.size()) + " materials, " + std::to_string(scene.lights.size()) +
          " punctual lights");

  ArchiveWriter writer = ArchiveWriter::Create(o.output);
  writer.AddChunk(ChunkKind::kMaterials, 0, EncodeMaterials(scene.materials), scene.materials.size());

  // The view's primary rays are traced chunk by chunk while each chunk is in memory.
  PrimaryVisibility primary_visibility(camera, o.width, o.height, o.spp, o.seed);
  double trace_s = 0;  // part of the "geometry" step, reported on its own

  // Algorithm 1 lines 2–9.
  timer.Step("geometry");
  std::vector<std::uint64_t> chunk_bytes;
  std::vector<ChunkEntry> geometry_entries;  // to read the chunks back for the VPL tracer
  GeometryStageResult geometry;
  {
    Progress bar("geometry chunks", (scene.triangle_count() + o.chunk_triangles - 1) / o.chunk_triangles);
    geometry = BuildGeometryChunks(scene, o.chunk_triangles, o.host_budget, temp.path(),
                                   [&](std::uint32_t index, const GeometryChunk& chunk) {
                                     const auto payload = EncodeGeometryChunk(chunk);
                                     geometry_entries.push_back(writer.AddChunk(
                                         ChunkKind::kGeometry, index, payload, chunk.triangles.size(), chunk.bounds));
                                     chunk_bytes.push_back(payload.size());
                                     const auto t_trace = std::chrono::steady_clock::now();
                                     primary_visibility.TraceChunk(chunk);
                                     trace_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t_trace).count();
                                     bar.Advance();
                                   });
  }
  if (!geometry.top_level.empty()) {
    std::vector<std::byte> top(geometry.top_level.size() * sizeof(layout::BvhNode));
    std::memcpy(top.data(), geometry.top_level.data(), top.size());
    writer.AddChunk(ChunkKind::kTopLevelBvh, 0, top, geometry.top_level.size(), geometry.scene_bounds);
  }

  // Algorithm 1 lines 11–18. Only each chunk tree's root and index entry stay in memory;
  // PARTITIONMATRIX and the light blocks read the trees back from the archive through a cache.
  timer.Step("lights");
  std::vector<ChunkEntry> light_entries;
  std::vector<std::uint32_t> light_roots;
  VplGenerationParams generation;
  generation.vpl_count = o.vpls;
  generation.bounces = o.bounces;
  generation.seed = o.seed;
  // The light paths are traced against the geometry chunks read back from the archive, one
  // chunk at a time (no scene-wide acceleration structure).
  const WrittenChunkReader readback(writer.temp_path());
  const WrittenGeometryChunks written_geometry(readback, std::move(geometry_entries));
  LightStageResult lights = BuildLightChunks(scene, written_geometry, generation, geometry.scene_bounds, o.chunk_vpls, o.host_budget,
                                             temp.path(), [&](std::uint32_t index, const LightTree& tree) {
                                               const auto payload = EncodeLightTree(tree);
                                               Bounds3 b;
                                               for (std::size_t i = 0; i < tree.leaf_position.size(); i += 3)
                                                 b.Extend(&tree.leaf_position[i]);
                                               light_entries.push_back(
                                                   writer.AddChunk(ChunkKind::kLights, index, payload, tree.leaf_count(), b));
                                               light_roots.push_back(tree.root);
                                             });
  if (lights.top_level.root != layout::kInvalidIndex)
    writer.AddChunk(ChunkKind::kTopLevelLightTree, 0, EncodeLightTree(lights.top_level), light_entries.size(),
                    lights.morton_bounds);
  const std::uint64_t light_cache_bytes =
      o.light_cache_bytes ? o.light_cache_bytes : std::uint64_t(double(o.host_budget) * kLightCacheBudgetFraction);
  const LightChunkCache light_chunks(light_roots, lights.chunk_vpls, light_cache_bytes, [&](std::uint32_t c) {
    return DecodeLightTree(readback.Read(light_entries[c]), readback.Where(light_entries[c]));
  });

  // The view: surface samples and CLUSTERSURFACESSAMPLES (line 20).
  timer.Step("samples");
  PrimaryStats primary;
  std::vector<layout::SurfaceSample> samples = primary_visibility.Samples(scene, &primary);
  timer.Step("cluster_samples");
  const SampleTree sample_tree = ClusterSurfaceSamples(samples);

  // PARTITIONMATRIX (line 22).
  timer.Step("partition");
  PartitionResult partition;
  if (!sample_tree.empty() && light_chunks.chunk_count() > 0) {
    // A budget below one sample against one VPL can never be met; PartitionMatrix would only
    // find that out after splitting the whole matrix down to its leaves (hours on a large
    // view), so say it now. (Fix from the build tests: a 500-byte budget took 11 s to fail on
    // a 64x64 Cornell box.)
    const std::uint64_t smallest = SubmatrixFootprintBytes(1, 1, 0);
    if (o.device_budget < smallest)
      ThrowResourceLimit("--device-budget " + std::to_string(o.device_budget) + " bytes cannot hold one sample and one VPL (" +
                         std::to_string(smallest) + " bytes): raise --device-budget to at least " +
                         std::to_string(smallest));
    StreamedLightHierarchy hierarchy(lights.top_level, light_chunks);
    PartitionOptions popt;
    popt.device_budget = o.device_budget;
    popt.min_split_samples = o.min_split_samples;
    popt.min_split_vpls = o.min_split_vpls;
    partition = PartitionMatrix(sample_tree, hierarchy, geometry.chunk_bounds, geometry.top_level, popt);
  }

  // PACKCHUNKINTOBLOCK (line 24) and the graph.
  timer.Step("pack");
  const PackResult pack = PackChunkIntoBlock(partition.submatrices, chunk_bytes, o.block_bytes);
  ViewChunk view;
  view.width = o.width;
  view.height = o.height;
  view.spp = o.spp;
  view.max_cut_size = kDefaultMaxCutSize;
  view.samples = std::move(samples);
  std::uint64_t light_block_bytes = 0;
  for (std::size_t b = 0; b < pack.light_blocks.size(); ++b) {
    const LightTree block = ExtractLightBlock(lights.top_level, light_chunks, pack.light_blocks[b].node, o.seed + b);
    const auto payload = EncodeLightTree(block);
    light_block_bytes += payload.size();
    writer.AddChunk(ChunkKind::kLightBlock, b, payload, block.leaf_count());
  }
  for (std::size_t s = 0; s < partition.submatrices.size(); ++s) {
    const Submatrix& m = partition.submatrices[s];
    const std::uint32_t block = pack.submatrix_light_block[s];
    // A light block is exactly the submatrix's subtree: its root is internal node 0, or leaf 0
    // when the subtree is a single VPL.
    const std::uint32_t root = pack.light_blocks[block].leaf_count == 1 ? layout::kLightLeafBit : 0u;
    view.submatrices.push_back({m.sample_first, m.sample_count, block, root});
  }
  // Mesh blocks; the vertices of submatrices without a potential occluder go to one extra,
  // empty mesh block (no chunks, no shadow rays).
  std::uint32_t mesh_blocks = std::uint32_t(pack.mesh_blocks.size());
  bool needs_empty_block = false;
  for (const auto& v : pack.vertices) needs_empty_block |= v.mesh_block == kNoMeshBlock;
  std::uint64_t mesh_block_bytes = 0;
  for (std::size_t b = 0; b < pack.mesh_blocks.size(); ++b) {
    ooc::MeshBlock mb;
    mb.chunks = pack.mesh_blocks[b].chunks;
    writer.AddChunk(ChunkKind::kMeshBlock, b, EncodeMeshBlock(mb), mb.chunks.size());
    mesh_block_bytes += pack.mesh_blocks[b].bytes;
  }
  const std::uint32_t empty_block = mesh_blocks;
  if (needs_empty_block) {
    writer.AddChunk(ChunkKind::kMeshBlock, empty_block, EncodeMeshBlock(ooc::MeshBlock{}), 0);
    ++mesh_blocks;
  }
  std::vector<ooc::GraphVertex> vertices;
  vertices.reserve(pack.vertices.size());
  for (const auto& v : pack.vertices)
    vertices.push_back({v.submatrix, v.mesh_block == kNoMeshBlock ? empty_block : v.mesh_block});
  const Graph graph = BuildGraph(std::uint32_t(view.submatrices.size()), mesh_blocks, vertices);
  // Issue 7: only the glossy lobe reads a sample's wo, so a scene without a glossy material
  // stores none (12 B less per sample); the decoder rebuilds it from the eye.
  if (GlossyMaterialCount(scene) == 0) {
    view.omitted_fields = kViewOmitsWo;
    view.eye = {camera.eye.x, camera.eye.y, camera.eye.z};
    writer.RequireFeatures(kFeatureViewOmittedFields);
  }
  const auto view_payload = EncodeViewChunk(view);
  writer.AddChunk(ChunkKind::kView, 0, view_payload, view.samples.size());
  const fs::path graph_path = GraphPathFor(o.output, o.view);
  WriteGraphFile(graph, graph_path);

  // Which effects the scene calls for (issue 7); shade picks its kernels from this.
  AnalysisInputs analysis;
  analysis.bounces = o.bounces;
  for (std::size_t b = 0; b < lights.stats.vpls_per_bounce.size(); ++b)
    (b == 0 ? analysis.direct_vpls : analysis.bounce_vpls) += lights.stats.vpls_per_bounce[b];
  analysis.emitter_samples = primary.emitter_hits;
  analysis.submatrices = partition.submatrices.size();
  for (const Submatrix& m : partition.submatrices)
    for (std::uint64_t w : m.potential_mesh_chunks)
      if (w) {
        ++analysis.submatrices_with_occluders;
        break;
      }
  const nlohmann::json effects = AnalyzeScene(scene, analysis);

  timer.Step("write");
  nlohmann::json v;
  v["name"] = o.view;
  v["resolution"] = {o.width, o.height};
  v["spp"] = o.spp;
  v["samples"] = view.samples.size();
  v["submatrices"] = view.submatrices.size();
  v["mesh_blocks"] = mesh_blocks;
  v["light_blocks"] = pack.light_blocks.size();
  v["vertices"] = graph.vertex_count();
  v["view_chunk"] = 0;
  v["graph_file"] = graph_path.filename().string();
  v["empty_mesh_block"] = needs_empty_block ? nlohmann::json(empty_block) : nlohmann::json(nullptr);
  v["camera"] = {{"eye", {camera.eye.x, camera.eye.y, camera.eye.z}},
                 {"target", {camera.target.x, camera.target.y, camera.target.z}},
                 {"up", {camera.up.x, camera.up.y, camera.up.z}},
                 {"fov_deg", camera.fov_deg},
                 {"fov_axis", FovAxisName(camera.fov_axis)}};
  nlohmann::json manifest;
  manifest["format"] = kManifestFormat;
  manifest["version"] = kManifestVersion;
  manifest["generator"] = std::string("ooc-prep ") + OOC_VERSION_STRING;
  manifest["scene"] = {{"source", o.input.filename().string()},
                       {"triangles", scene.triangle_count()},
                       {"materials", scene.materials.size()},
                       {"punctual_lights", scene.lights.size()},
                       {"vpls", lights.stats.vpls},
                       {"bounces", o.bounces},
                       {"seed", o.seed},
                       {"dropped_triangles", scene.stats.dropped()}};
  manifest["views"] = nlohmann::json::array({v});
  manifest["effects"] = effects;
  writer.AddChunk(ChunkKind::kManifest, 0, EncodeManifest(manifest), 1);
  writer.Finish();
  timer.Stop();

  summary["archive"] = o.output.string();
  summary["graph"] = graph_path.string();
  summary["archive_bytes"] = fs::file_size(o.output);
  summary["geometry"] = {{"triangles", scene.triangle_count()},
                         {"chunks", geometry.chunk_bounds.size()},
                         {"references", geometry.references},
                         {"sort_runs", geometry.sort_runs}};
  summary["lights"] = {{"vpls", lights.stats.vpls},
                       {"chunks", light_chunks.chunk_count()},
                       {"paths", lights.stats.paths},
                       {"trace_passes", lights.stats.passes},
                       {"trace_chunk_loads", lights.stats.chunks_loaded},
                       {"vpls_per_bounce", lights.stats.vpls_per_bounce},
                       {"sort_runs", lights.sort_runs}};
  const LightChunkCacheStats cache = light_chunks.stats();
  summary["lights"]["cache"] = {{"budget_bytes", light_chunks.budget_bytes()}, {"loads", cache.loads},
                                {"hits", cache.hits}, {"evictions", cache.evictions},
                                {"peak_bytes", cache.peak_bytes}};
  summary["view"] = v;
  summary["effects"] = effects;
  summary["view"]["primary_rays"] = primary.rays;
  summary["view"]["emitter_hits"] = primary.emitter_hits;
  summary["partition"] = {{"pairs_processed", partition.stats.pairs_processed},
                          {"batches", partition.stats.batches},
                          {"budget_splits", partition.stats.budget_splits},
                          {"max_footprint_bytes", partition.stats.max_footprint_bytes}};
  summary["blocks"] = {{"light_block_bytes", light_block_bytes}, {"mesh_block_bytes", mesh_block_bytes}};
  seconds["primary_rays"] = trace_s;
  seconds["total"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  LogInfo("wrote " + o.output.string() + " (" + FormatBytes(summary["archive_bytes"]) + ") and " + graph_path.string() +
          ": " + std::to_string(view.submatrices.size()) + " submatrices, " + std::to_string(mesh_blocks) +
          " mesh blocks, " + std::to_string(graph.vertex_count()) + " graph vertices");
  return summary;
}

}  // namespace ooc::prep
