// The view stage (stages.h), shared by `ooc-prep build` and `ooc-prep view`: surface samples,
// CLUSTERSURFACESSAMPLES, PARTITIONMATRIX, PACKCHUNKINTOBLOCK with its blocks, the view chunk and
// the graph file, all made from the archive's scene half (ArchiveScene) read back chunk by chunk.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <deque>
#include <future>
#include <memory>
#include <optional>
#include <thread>
#include <tuple>
#include <utility>

#include "ooc/format/chunks.h"
#include "ooc/format/error.h"
#include "ooc/format/footprint.h"
#include "ooc/format/graph.h"
#include "ooc/format/log.h"
#include "ooc/format/shading_chunk.h"
#include "ooc/format/view_chunk.h"
#include "ooc/prep/view/light_blocks.h"
#include "ooc/prep/view/pack.h"
#include "ooc/prep/view/sample_tree.h"
#include "stages.h"

namespace ooc::prep {

std::filesystem::path GraphPathFor(const std::filesystem::path& archive, const std::string& view) {
  std::filesystem::path p = archive;
  p += "." + view + ".oocg";
  return p;
}

ViewParams BuildViewParams(const BuildOptions& o, const Camera& camera, bool glossy) {
  ViewParams p;
  p.name = o.view;
  p.camera = camera;
  p.width = o.width;
  p.height = o.height;
  p.spp = o.spp;
  p.adaptive_spp = o.adaptive_spp;
  p.seed = o.seed;
  p.max_cut_size = o.max_cut_size;
  p.device_budget = o.device_budget;
  p.block_bytes = o.block_bytes;
  p.min_split_samples = o.min_split_samples;
  p.min_split_vpls = o.min_split_vpls;
  p.initial_light_depth = o.initial_light_depth;
  p.raise_split_floors = !o.split_floors_given;
  p.compact_light_blocks = !o.full_light_blocks;
  p.light_cache_bytes = o.light_cache_bytes
                            ? o.light_cache_bytes
                            : std::uint64_t(double(o.host_budget) * kLightCacheBudgetFraction);
  p.glossy = glossy;
  return p;
}

void CheckViewParams(const ViewParams& p) {
  if (p.name.empty() || p.name.find_first_of("/\\ \t") != std::string::npos)
    ThrowBadArguments("--view: '" + p.name + "' must be a non-empty name without slashes or spaces");
  if (p.spp == 0) ThrowBadArguments("--spp must be at least 1");
  if (std::uint64_t(p.width) * p.height * (p.spp + (p.adaptive_spp ? 1 : 0)) >= (1ull << 32))
    ThrowResourceLimit("--resolution × --spp gives 2^32 or more samples; lower one of them");
  if (p.max_cut_size == 0 || p.max_cut_size > kMaxCutSizeLimit)
    ThrowBadArguments("--max-cut must be between 1 and " + std::to_string(kMaxCutSizeLimit));
  if (p.block_bytes == 0) ThrowBadArguments("--block-bytes must be positive");
  if (p.device_budget == 0) ThrowBadArguments("--device-budget must be positive");
  if (p.min_split_samples == 0 || p.min_split_vpls == 0)
    ThrowBadArguments("--min-split-samples and --min-split-vpls must be at least 1");
  if (p.initial_light_depth > kMaxInitialLightDepth)
    ThrowBadArguments("--initial-light-depth must be from 0 to " + std::to_string(kMaxInitialLightDepth));
}

ManifestViewPrep ViewPrepOf(const ViewParams& p) {
  ManifestViewPrep r;
  r.adaptive_spp = p.adaptive_spp;
  r.max_cut = p.max_cut_size;
  r.device_budget = p.device_budget;
  r.block_bytes = p.block_bytes;
  r.min_split_samples = p.min_split_samples;
  r.min_split_vpls = p.min_split_vpls;
  r.initial_light_depth = p.initial_light_depth;
  return r;
}

void AddViewSummary(bool adaptive_spp, const ViewStageResult& view, nlohmann::json& summary) {
  summary["view"] = ManifestViewJson(view.manifest);
  summary["view"]["primary_rays"] = view.primary.rays;
  summary["view"]["emitter_hits"] = view.primary.emitter_hits;
  summary["view"]["chunks_traced"] = view.primary.chunks_traced;
  if (adaptive_spp) summary["view"]["refined_pixels"] = view.primary.refined_pixels;
  if (view.primary.refine_candidates > 0)
    summary["view"]["refine_candidates"] = view.primary.refine_candidates;
  if (view.primary.coverage_pixels > 0) {
    summary["view"]["emitter_coverage_pixels"] = view.primary.coverage_pixels;
    summary["view"]["emitter_coverage_rays"] = view.primary.coverage_rays;
    summary["view"]["emitter_coverage_samples"] = view.primary.coverage_samples;
  }
  const PartitionStats& partition = view.partition.stats;
  summary["partition"] = {{"pairs_processed", partition.pairs_processed},
                          {"reused_splits", partition.reused_splits},
                          {"batches", partition.batches},
                          {"budget_splits", partition.budget_splits},
                          {"max_footprint_bytes", partition.max_footprint_bytes},
                          {"promised_device_bytes", view.promised_budget_bytes},
                          {"min_split_samples", view.min_split_samples},
                          {"min_split_vpls", view.min_split_vpls},
                          {"split_floor_raises", view.split_floor_raises}};
  summary["blocks"] = {{"light_block_bytes", view.light_block_bytes},
                       {"mesh_block_bytes", view.mesh_block_bytes}};
  summary["time_s"]["primary_rays"] = view.trace_s;
}

nlohmann::json ViewCacheJson(const ViewStageResult& view) {
  const LightChunkCacheStats& cache = view.light_cache;
  return {{"budget_bytes", view.light_cache_budget},
          {"loads", cache.loads},
          {"hits", cache.hits},
          {"evictions", cache.evictions},
          {"peak_bytes", cache.peak_bytes}};
}

namespace {

namespace fs = std::filesystem;

// The view's primary rays against every geometry chunk some ray can still reach, each read back
// with its shading chunk, decoded, traced and dropped (chunk_tracer.h: the same closest-hit code
// as the light paths). Returns the seconds spent.
double TracePrimaryRays(PrimaryVisibility& primary, const ArchiveScene& scene,
                        const WrittenChunkReader& chunks) {
  const auto t0 = std::chrono::steady_clock::now();
  Progress bar("primary rays", scene.geometry.size());
  for (std::size_t c = 0; c < scene.geometry.size(); ++c) {
    if (primary.AnyRayEnters(scene.chunk_bounds[c])) {
      const GeometryChunk geometry =
          DecodeGeometryChunk(chunks.Read(scene.geometry[c]), chunks.Where(scene.geometry[c]));
      const ShadingChunk shading =
          DecodeShadingChunk(chunks.Read(scene.shading[c]), chunks.Where(scene.shading[c]));
      if (shading.triangle_count != geometry.triangles.size())
        ThrowBadInput(chunks.Where(scene.shading[c]) + ": " + std::to_string(shading.triangle_count) +
                      " records for the " + std::to_string(geometry.triangles.size()) +
                      " triangles of its geometry chunk");
      primary.TraceChunk(geometry, shading);
    }
    bar.Advance();
  }
  bar.Finish();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// PARTITIONMATRIX of the view's sample tree against the two-level light hierarchy.
// `partition_budget`: what each submatrix may take of --device-budget; `held_back`: the rest
// (the smallest sample window), added to the least budget a failure names. Where the floors
// were not chosen (p.raise_split_floors) and the matrix overflows the graph's ids, the floors
// are raised (PartitionMatrixRaisingFloors) and `p` keeps the raised ones, for the manifest and
// the partitions after this one.
PartitionResult Partition(ViewParams& p, const SampleTree& sample_tree, const ArchiveScene& scene,
                          const LightChunkCache& light_chunks, std::uint64_t partition_budget,
                          std::uint64_t held_back) {
  if (sample_tree.empty() || light_chunks.chunk_count() == 0) return {};
  // A budget below one sample against one VPL can never be met; PartitionMatrix would only
  // find that out after splitting the whole matrix down to its leaves (seconds on a tiny view,
  // hours on a large one), so say it now.
  const std::uint64_t smallest = SubmatrixFootprintBytes(1, 1, 0);
  if (partition_budget < smallest)
    ThrowResourceLimit("--device-budget " + std::to_string(p.device_budget) +
                       " bytes cannot hold one sample and one VPL beside the smallest sample window (" +
                       std::to_string(smallest + held_back) + " bytes): raise --device-budget to at least " +
                       std::to_string(smallest + held_back));
  StreamedLightHierarchy hierarchy(scene.top_level_lights, light_chunks);
  PartitionOptions popt;
  popt.device_budget = partition_budget;
  popt.held_back_bytes = held_back;
  popt.min_split_samples = p.min_split_samples;
  popt.max_cut_size = p.max_cut_size;
  popt.min_split_vpls = p.min_split_vpls;
  popt.initial_light_depth = p.initial_light_depth;
  FloorRaisedPartition raised = PartitionMatrixRaisingFloors(sample_tree, hierarchy, scene.chunk_bounds,
                                                             scene.top_level, popt, p.raise_split_floors);
  p.min_split_samples = raised.min_split_samples;
  p.min_split_vpls = raised.min_split_vpls;
  p.split_floor_raises += raised.raises;
  return std::move(raised.partition);
}

// The largest vertex (light block + pass state + mesh block) as ooc-shade will allocate it
// (footprint.h's formulas at kPromisedBufferSlack): the light block's payload with the bounce
// array, the state at the widest cut entries and the view's cut size, the mesh block's chunks.
std::uint64_t LargestVertexBytes(const PartitionResult& partition, const PackResult& pack,
                                 std::uint32_t max_cut_size, bool compact) {
  const std::uint64_t slack = kPromisedBufferSlack;
  const std::uint64_t max_cut =
      std::min<std::uint64_t>(max_cut_size ? max_cut_size : kDefaultMaxCutSize, kMaxCutSizeLimit);
  std::uint64_t largest = 0;
  for (const GraphVertex& v : pack.vertices) {
    const std::uint64_t leaves = pack.light_blocks[pack.submatrix_light_block[v.submatrix]].leaf_count;
    const std::uint64_t internals = leaves ? leaves - 1 : 0;
    // A compact block at its largest: with float normals (a spot or directional VPL in it).
    std::uint64_t bytes =
        LightBlockBytesOnDevice(compact ? CompactLightBlockPayloadBytes(leaves, internals, true, true)
                                        : LightTreePayloadBytes(leaves, internals, true),
                                slack);
    bytes += CutStateBytesOnDevice(partition.submatrices[v.submatrix].sample_count, std::min(leaves, max_cut),
                                   kPromisedCutEntryBytes, slack);
    if (v.mesh_block != kNoMeshBlock) {
      const MeshBlock& m = pack.mesh_blocks[v.mesh_block];
      bytes += MeshBlockBytesOnDevice(m.bytes, m.chunks.size(), slack);
    }
    largest = std::max(largest, bytes);
  }
  return largest;
}

// One light block per packed light subtree, ids `first` + pack order; returns their payload bytes.
std::uint64_t WriteLightBlocks(const PackResult& pack, const LightTree& top_level,
                               const LightChunkCache& light_chunks, std::uint64_t seed, std::uint64_t first,
                               bool compact, ArchiveWriter& writer) {
  if (compact && !pack.light_blocks.empty()) writer.RequireFeatures(kFeatureCompactLightBlocks);
  // Each block is extracted and encoded on a worker thread (the blocks are independent and the
  // cache is thread-safe), a few at a time, and written in block order here.
  struct Encoded {
    std::vector<std::byte> payload;
    std::uint64_t leaves = 0;
  };
  auto encode = [&](std::size_t b) {
    const LightTree block = ExtractLightBlock(top_level, light_chunks, pack.light_blocks[b].node, seed + b);
    return Encoded{compact ? EncodeCompactLightBlock(block) : EncodeLightTree(block), block.leaf_count()};
  };
  std::uint64_t bytes = 0;
  auto write = [&](std::size_t b, Encoded&& e) {
    bytes += e.payload.size();
    writer.AddChunk(ChunkKind::kLightBlock, first + b, e.payload, e.leaves);
  };
  const std::size_t in_flight = std::max(1u, std::min(std::thread::hardware_concurrency(), 4u)) + 1;
  std::deque<std::future<Encoded>> jobs;  // blocks next_write.. in order
  std::size_t next_write = 0;
  for (std::size_t b = 0; b < pack.light_blocks.size(); ++b) {
    jobs.push_back(std::async(std::launch::async, encode, b));
    while (!jobs.empty() && (jobs.size() >= in_flight ||
                             jobs.front().wait_for(std::chrono::seconds(0)) == std::future_status::ready)) {
      write(next_write++, jobs.front().get());
      jobs.pop_front();
    }
  }
  for (; !jobs.empty(); jobs.pop_front()) write(next_write++, jobs.front().get());
  return bytes;
}

struct MeshBlocks {
  std::uint32_t count = 0;  // with the empty block, when there is one
  std::optional<std::uint32_t> empty_block;
  std::uint64_t bytes = 0;  // of the geometry chunks the blocks name
};

// The packed mesh blocks, ids `first` + pack order; the vertices of submatrices without a
// potential occluder go to one extra, empty mesh block (no chunks, no shadow rays) after them.
MeshBlocks WriteMeshBlocks(const PackResult& pack, std::uint64_t first, ArchiveWriter& writer) {
  MeshBlocks out;
  out.count = std::uint32_t(pack.mesh_blocks.size());
  for (std::size_t b = 0; b < pack.mesh_blocks.size(); ++b) {
    ooc::MeshBlock mb;
    mb.chunks = pack.mesh_blocks[b].chunks;
    writer.AddChunk(ChunkKind::kMeshBlock, first + b, EncodeMeshBlock(mb), mb.chunks.size());
    out.bytes += pack.mesh_blocks[b].bytes;
  }
  bool needs_empty_block = false;
  for (const auto& v : pack.vertices) needs_empty_block |= v.mesh_block == kNoMeshBlock;
  if (needs_empty_block) {
    out.empty_block = out.count;
    writer.AddChunk(ChunkKind::kMeshBlock, first + out.count, EncodeMeshBlock(ooc::MeshBlock{}), 0);
    ++out.count;
  }
  return out;
}

// The view chunk's submatrices: sample range, light block (among the view's) and the block's root.
std::vector<layout::SubmatrixRecord> ViewSubmatrices(const PartitionResult& partition,
                                                     const PackResult& pack) {
  std::vector<layout::SubmatrixRecord> out;
  for (std::size_t s = 0; s < partition.submatrices.size(); ++s) {
    const Submatrix& m = partition.submatrices[s];
    const std::uint32_t block = pack.submatrix_light_block[s];
    // A light block is exactly the submatrix's subtree: its root is internal node 0, or leaf 0
    // when the subtree is a single VPL.
    const std::uint32_t root = pack.light_blocks[block].leaf_count == 1 ? layout::kLightLeafBit : 0u;
    out.push_back({m.sample_first, m.sample_count, block, root});
  }
  return out;
}

// The graph over the submatrices and mesh blocks, from the packed vertices.
Graph ViewGraph(const PackResult& pack, std::uint32_t submatrices, const MeshBlocks& mesh) {
  std::vector<ooc::GraphVertex> vertices;
  vertices.reserve(pack.vertices.size());
  for (const auto& v : pack.vertices)
    vertices.push_back({v.submatrix, v.mesh_block == kNoMeshBlock ? *mesh.empty_block : v.mesh_block});
  return BuildGraph(submatrices, mesh.count, vertices);
}

}  // namespace

ViewStageResult ViewStage(const ViewParams& params, const ArchiveScene& scene,
                          const WrittenChunkReader& chunks, const ViewIds& ids, const fs::path& graph_path,
                          StepTimer& timer, ArchiveWriter& writer) {
  CheckViewParams(params);
  ViewParams p = params;  // the partition may raise its split floors
  ViewStageResult out;
  timer.Step("samples");
  // Without textures the rays' texture coordinates are never read: not kept (24 B per ray).
  PrimaryVisibility primary(p.camera, p.width, p.height,
                            {p.spp, p.adaptive_spp, p.seed, !scene.textures.empty()});
  out.trace_s = TracePrimaryRays(primary, scene, chunks);
  // --adaptive-spp: the jittered rays of the pixels whose centre hits differ from a neighbour's.
  if (primary.AddRefinementRays(scene.textures) > 0) out.trace_s += TracePrimaryRays(primary, scene, chunks);
  // A second pass for the emitter coverage rays (--spp > 1): they weight the emitter edges.
  if (primary.AddEmitterCoverageRays(scene.materials) > 0)
    out.trace_s += TracePrimaryRays(primary, scene, chunks);
  ViewChunk view;
  view.width = p.width;
  view.height = p.height;
  view.spp = p.spp;
  view.max_cut_size = p.max_cut_size;
  // With textures, each sample's texture colour too (empty when no sample is on a textured
  // material); it follows its sample into sample-tree order.
  view.samples = primary.Samples(scene.materials, scene.textures, &out.primary, &view.texture_color);
  timer.Step("cluster_samples");
  const SampleTree sample_tree = ClusterSurfaceSamples(
      view.samples, kDefaultMaxLeafSamples, view.texture_color.empty() ? nullptr : &view.texture_color);

  timer.Step("partition");
  // PARTITIONMATRIX and the light blocks read the chunk trees back from the archive.
  // A chunk the cache evicted and loads again is not validated again: its bytes are the ones
  // validated at its first load (the read checks the chunk's checksum), and the walk over the
  // whole tree was most of PARTITIONMATRIX's time (each light chunk of the 25 M-triangle museum
  // was loaded about 55 times, docs/bench-prep.md).
  const auto validated = std::make_unique<std::atomic<bool>[]>(scene.lights.size());
  const LightChunkCache light_chunks(
      scene.light_roots, scene.light_vpls, p.light_cache_bytes, [&](std::uint32_t c) {
        const bool validate = !validated[c].load(std::memory_order_acquire);
        LightTree tree =
            DecodeLightTree(chunks.Read(scene.lights[c]), chunks.Where(scene.lights[c]), validate);
        if (validate) validated[c].store(true, std::memory_order_release);
        return tree;
      });
  // Prep promises what shade keeps (footprint.h): every vertex as shade allocates it beside the
  // smallest sample window fits --device-budget. Beyond that promise, prep aims every vertex at
  // kVertexBudgetFraction of the budget, so that the sample windows beside the largest vertex
  // hold many samples (a vertex at nearly the whole budget left 1,694-sample windows on the
  // museum, docs/bench-render.md). The partition starts at the smaller of the two; where a
  // packed vertex (its light block's payload, its mesh block) is still above the aim, the
  // partition is run again with that much less, a few times. Missing the aim is no failure
  // (a mesh block may be larger than it): prep gives up with exit 5 only where the promise
  // itself cannot be met, and keeps the last partition that met it.
  const bool textures = !view.texture_color.empty();
  const std::uint64_t held_back =
      PromisedBudgetBytes(0, view.samples.size(), scene.materials.size(), textures);
  const std::uint64_t aim = VertexBudgetAim(p.device_budget);
  std::uint64_t partition_budget = p.device_budget > held_back ? p.device_budget - held_back : 0;
  partition_budget = std::min(partition_budget, std::max(aim, SubmatrixFootprintBytes(1, 1, 0)));
  PackResult pack;
  std::optional<std::pair<PartitionResult, PackResult>> kept;  // the last that met the promise
  std::uint64_t kept_need = 0;
  std::pair<std::uint32_t, std::uint32_t> kept_floors;
  for (int attempt = 0;; ++attempt) {
    out.partition = Partition(p, sample_tree, scene, light_chunks, partition_budget, held_back);
    if (attempt == 0) timer.Step("pack");
    pack = PackChunkIntoBlock(out.partition.submatrices, scene.chunk_bytes, p.block_bytes);
    const std::uint64_t largest =
        LargestVertexBytes(out.partition, pack, p.max_cut_size, p.compact_light_blocks);
    const std::uint64_t need =
        PromisedBudgetBytes(largest, view.samples.size(), scene.materials.size(), textures);
    out.promised_budget_bytes = need;
    if (out.partition.submatrices.empty()) break;
    constexpr int kMaxAttempts = 6;
    const std::uint64_t smallest = SubmatrixFootprintBytes(1, 1, 0);
    if (need <= p.device_budget) {
      // The promise holds; go on towards the aim while the partition can still shrink.
      const std::uint64_t over_aim = largest > aim ? largest - aim : 0;
      if (over_aim == 0 || attempt + 1 == kMaxAttempts || partition_budget <= over_aim + smallest) break;
      kept.emplace(std::move(out.partition), std::move(pack));
      kept_need = need;
      kept_floors = {p.min_split_samples, p.min_split_vpls};
      partition_budget -= over_aim;
      continue;
    }
    if (kept) {  // shrinking towards the aim broke the promise: the last partition that kept it
      out.partition = std::move(kept->first);
      pack = std::move(kept->second);
      out.promised_budget_bytes = kept_need;
      std::tie(p.min_split_samples, p.min_split_vpls) = kept_floors;  // its floors, if raised since
      break;
    }
    const std::uint64_t over = need - p.device_budget;
    if (attempt + 1 == kMaxAttempts || partition_budget <= over + smallest)
      ThrowResourceLimit(
          "--device-budget " + std::to_string(p.device_budget) +
          " bytes: the largest vertex ooc-shade would load (light block, state and mesh "
          "block) needs " +
          std::to_string(need) +
          " bytes with the smallest sample window beside it: raise --device-budget to at least " +
          std::to_string(need) + " (or lower --block-bytes)");
    partition_budget -= over;
  }
  out.light_block_bytes = WriteLightBlocks(pack, scene.top_level_lights, light_chunks, p.seed,
                                           ids.light_block_first, p.compact_light_blocks, writer);
  view.submatrices = ViewSubmatrices(out.partition, pack);
  const MeshBlocks mesh = WriteMeshBlocks(pack, ids.mesh_block_first, writer);
  out.mesh_block_bytes = mesh.bytes;
  const Graph graph = ViewGraph(pack, std::uint32_t(view.submatrices.size()), mesh);
  // Only the glossy lobe reads a sample's wo, so a scene without a glossy material stores none
  // (12 B less per sample); the decoder rebuilds it from the eye.
  const Camera& camera = p.camera;
  if (!p.glossy) {
    view.omitted_fields = kViewOmitsWo;
    view.eye = {camera.eye.x, camera.eye.y, camera.eye.z};
    writer.RequireFeatures(kFeatureViewOmittedFields);
  }
  if (!view.texture_color.empty()) writer.RequireFeatures(kFeatureViewTextureColor);
  if (ids.light_block_first || ids.mesh_block_first) writer.RequireFeatures(kFeatureViewBlockFirst);
  writer.AddChunk(ChunkKind::kView, ids.view_chunk, EncodeViewChunk(view), view.samples.size());
  out.graph_path = graph_path;
  WriteGraphFile(graph, out.graph_path);

  ManifestView& entry = out.manifest;
  entry.name = p.name;
  entry.width = p.width;
  entry.height = p.height;
  entry.spp = p.spp;
  entry.samples = view.samples.size();
  entry.submatrices = view.submatrices.size();
  entry.mesh_blocks = mesh.count;
  entry.light_blocks = pack.light_blocks.size();
  entry.vertices = graph.vertex_count();
  entry.view_chunk = ids.view_chunk;
  entry.graph_file = out.graph_path.filename().string();
  entry.empty_mesh_block = mesh.empty_block;
  entry.light_block_first = ids.light_block_first;
  entry.mesh_block_first = ids.mesh_block_first;
  entry.camera = ManifestCamera{{camera.eye.x, camera.eye.y, camera.eye.z},
                                {camera.target.x, camera.target.y, camera.target.z},
                                {camera.up.x, camera.up.y, camera.up.z},
                                camera.fov_deg,
                                FovAxisName(camera.fov_axis)};
  if (camera.near_clip > 0) entry.camera->near_clip = camera.near_clip;
  if (std::isfinite(camera.far_clip)) entry.camera->far_clip = camera.far_clip;
  entry.prep = ViewPrepOf(p);
  out.min_split_samples = p.min_split_samples;
  out.min_split_vpls = p.min_split_vpls;
  out.split_floor_raises = p.split_floor_raises;

  out.analysis.emitter_samples = out.primary.emitter_hits;
  out.analysis.textured_samples = out.primary.textured_samples;
  for (std::uint32_t m = 0; m < scene.materials.size(); ++m)
    if (scene.textures.HasBaseColor(m)) ++out.analysis.textured_materials;
  out.analysis.submatrices = out.partition.submatrices.size();
  for (const Submatrix& m : out.partition.submatrices)
    for (std::uint64_t w : m.potential_mesh_chunks)
      if (w) {
        ++out.analysis.submatrices_with_occluders;
        break;
      }
  out.light_cache = light_chunks.stats();
  out.light_cache_budget = light_chunks.budget_bytes();
  return out;
}

}  // namespace ooc::prep
