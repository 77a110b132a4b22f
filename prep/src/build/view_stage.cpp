// The view stage of `ooc-prep build` (stages.h): surface samples, CLUSTERSURFACESSAMPLES,
// PARTITIONMATRIX, PACKCHUNKINTOBLOCK with its blocks, the view chunk and the graph file.
#include <optional>
#include <utility>

#include "ooc/format/chunks.h"
#include "ooc/format/error.h"
#include "ooc/format/footprint.h"
#include "ooc/format/graph.h"
#include "ooc/format/view_chunk.h"
#include "ooc/prep/import/scene_analysis.h"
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

namespace {

namespace fs = std::filesystem;

// PARTITIONMATRIX of the view's sample tree against the two-level light hierarchy.
PartitionResult Partition(const BuildOptions& o, const SampleTree& sample_tree, const LightTree& top_level,
                          const LightChunkCache& light_chunks, const GeometryStageResult& geometry) {
  if (sample_tree.empty() || light_chunks.chunk_count() == 0) return {};
  // A budget below one sample against one VPL can never be met; PartitionMatrix would only
  // find that out after splitting the whole matrix down to its leaves (seconds on a tiny view,
  // hours on a large one), so say it now.
  const std::uint64_t smallest = SubmatrixFootprintBytes(1, 1, 0);
  if (o.device_budget < smallest)
    ThrowResourceLimit("--device-budget " + std::to_string(o.device_budget) +
                       " bytes cannot hold one sample and one VPL (" + std::to_string(smallest) +
                       " bytes): raise --device-budget to at least " + std::to_string(smallest));
  StreamedLightHierarchy hierarchy(top_level, light_chunks);
  PartitionOptions popt;
  popt.device_budget = o.device_budget;
  popt.min_split_samples = o.min_split_samples;
  popt.max_cut_size = o.max_cut_size;
  popt.min_split_vpls = o.min_split_vpls;
  return PartitionMatrix(sample_tree, hierarchy, geometry.chunk_bounds, geometry.top_level, popt);
}

// One light block per packed light subtree, ids in pack order; returns their payload bytes.
std::uint64_t WriteLightBlocks(const PackResult& pack, const LightTree& top_level,
                               const LightChunkCache& light_chunks, std::uint64_t seed,
                               ArchiveWriter& writer) {
  std::uint64_t bytes = 0;
  for (std::size_t b = 0; b < pack.light_blocks.size(); ++b) {
    const LightTree block = ExtractLightBlock(top_level, light_chunks, pack.light_blocks[b].node, seed + b);
    const auto payload = EncodeLightTree(block);
    bytes += payload.size();
    writer.AddChunk(ChunkKind::kLightBlock, b, payload, block.leaf_count());
  }
  return bytes;
}

struct MeshBlocks {
  std::uint32_t count = 0;  // with the empty block, when there is one
  std::optional<std::uint32_t> empty_block;
  std::uint64_t bytes = 0;  // of the geometry chunks the blocks name
};

// The packed mesh blocks, ids in pack order; the vertices of submatrices without a potential
// occluder go to one extra, empty mesh block (no chunks, no shadow rays) after them.
MeshBlocks WriteMeshBlocks(const PackResult& pack, ArchiveWriter& writer) {
  MeshBlocks out;
  out.count = std::uint32_t(pack.mesh_blocks.size());
  for (std::size_t b = 0; b < pack.mesh_blocks.size(); ++b) {
    ooc::MeshBlock mb;
    mb.chunks = pack.mesh_blocks[b].chunks;
    writer.AddChunk(ChunkKind::kMeshBlock, b, EncodeMeshBlock(mb), mb.chunks.size());
    out.bytes += pack.mesh_blocks[b].bytes;
  }
  bool needs_empty_block = false;
  for (const auto& v : pack.vertices) needs_empty_block |= v.mesh_block == kNoMeshBlock;
  if (needs_empty_block) {
    out.empty_block = out.count;
    writer.AddChunk(ChunkKind::kMeshBlock, out.count, EncodeMeshBlock(ooc::MeshBlock{}), 0);
    ++out.count;
  }
  return out;
}

// The view chunk's submatrices: sample range, light block and the block's root.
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

ViewStageResult ViewStage(const BuildOptions& o, const ImportStageResult& input,
                          PrimaryVisibility& primary_visibility, const GeometryArchiveResult& geometry,
                          const LightTree& top_level, const LightChunkCache& light_chunks, StepTimer& timer,
                          ArchiveWriter& writer) {
  ViewStageResult out;
  timer.Step("samples");
  ViewChunk view;
  view.width = o.width;
  view.height = o.height;
  view.spp = o.spp;
  view.max_cut_size = o.max_cut_size;
  // With textures, each sample's texture colour too (empty when no sample is on a textured
  // material); it follows its sample into sample-tree order.
  view.samples = primary_visibility.Samples(input.scene, &out.primary, &view.texture_color);
  timer.Step("cluster_samples");
  const SampleTree sample_tree = ClusterSurfaceSamples(
      view.samples, kDefaultMaxLeafSamples, view.texture_color.empty() ? nullptr : &view.texture_color);

  timer.Step("partition");
  out.partition = Partition(o, sample_tree, top_level, light_chunks, geometry.built);

  timer.Step("pack");
  const PackResult pack = PackChunkIntoBlock(out.partition.submatrices, geometry.chunk_bytes, o.block_bytes);
  out.light_block_bytes = WriteLightBlocks(pack, top_level, light_chunks, o.seed, writer);
  view.submatrices = ViewSubmatrices(out.partition, pack);
  const MeshBlocks mesh = WriteMeshBlocks(pack, writer);
  out.mesh_block_bytes = mesh.bytes;
  const Graph graph = ViewGraph(pack, std::uint32_t(view.submatrices.size()), mesh);
  // Only the glossy lobe reads a sample's wo, so a scene without a glossy material stores none
  // (12 B less per sample); the decoder rebuilds it from the eye.
  const Camera& camera = input.camera;
  if (GlossyMaterialCount(input.scene) == 0) {
    view.omitted_fields = kViewOmitsWo;
    view.eye = {camera.eye.x, camera.eye.y, camera.eye.z};
    writer.RequireFeatures(kFeatureViewOmittedFields);
  }
  if (!view.texture_color.empty()) writer.RequireFeatures(kFeatureViewTextureColor);
  writer.AddChunk(ChunkKind::kView, 0, EncodeViewChunk(view), view.samples.size());
  out.graph_path = GraphPathFor(o.output, o.view);
  WriteGraphFile(graph, out.graph_path);

  ManifestView& entry = out.manifest;
  entry.name = o.view;
  entry.width = o.width;
  entry.height = o.height;
  entry.spp = o.spp;
  entry.samples = view.samples.size();
  entry.submatrices = view.submatrices.size();
  entry.mesh_blocks = mesh.count;
  entry.light_blocks = pack.light_blocks.size();
  entry.vertices = graph.vertex_count();
  entry.view_chunk = 0;
  entry.graph_file = out.graph_path.filename().string();
  entry.empty_mesh_block = mesh.empty_block;
  entry.camera = ManifestCamera{{camera.eye.x, camera.eye.y, camera.eye.z},
                                {camera.target.x, camera.target.y, camera.target.z},
                                {camera.up.x, camera.up.y, camera.up.z},
                                camera.fov_deg,
                                FovAxisName(camera.fov_axis)};
  return out;
}

}  // namespace ooc::prep
