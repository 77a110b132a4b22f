// The scene stages of `ooc-prep build` (stages.h): import, then the geometry and the light
// halves of the archive, each streaming its chunks into the archive as they are built, and
// reading that half back for the view stage.
#include "stages.h"

#include <algorithm>
#include <cstring>
#include <utility>

#include "ooc/format/chunks.h"
#include "ooc/format/error.h"
#include "ooc/format/log.h"
#include "ooc/format/shading_chunk.h"
#include "ooc/format/units.h"
#include "ooc/prep/view/triangle_shading.h"

namespace ooc::prep {

namespace fs = std::filesystem;

void StepTimer::Step(const std::string& name) {
  Stop();
  name_ = name;
  start_ = std::chrono::steady_clock::now();
  LogDebug("step: " + name);
}

void StepTimer::Stop() {
  if (name_.empty()) return;
  out_[name_] = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  name_.clear();
}

ImportStageResult ImportStage(const BuildOptions& o, const fs::path& temp) {
  const ImportOptions import{o.defines, o.host_budget / 2};
  Scene scene = o.stream_import ? ImportSceneStreamed(o.input, temp / "triangles.bin", import)
                                : ImportScene(o.input, import);
  const Camera camera = ResolveCamera(scene.camera, o.camera);
  LogInfo("imported " + o.input.string() + ": " + std::to_string(scene.triangle_count()) + " triangles, " +
          std::to_string(scene.materials.size()) + " materials, " + std::to_string(scene.lights.size()) +
          " punctual lights");
  return {std::move(scene), camera};
}

namespace {

// The shading records of a chunk's triangles, in its triangle order. A streamed scene reads the
// triangles from its file in prim order, a few reads per chunk (Scene::ReadTriangles).
ShadingChunk ChunkShading(const Scene& scene, const GeometryChunk& chunk) {
  std::vector<std::pair<std::uint64_t, std::uint32_t>> order(chunk.triangles.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = {chunk.triangles[i].prim_id, std::uint32_t(i)};
  std::sort(order.begin(), order.end());
  std::vector<std::uint64_t> prims(order.size());
  for (std::size_t k = 0; k < order.size(); ++k) prims[k] = order[k].first;
  std::vector<SceneTriangle> sorted(order.size());
  scene.ReadTriangles(prims, sorted);
  std::vector<SceneTriangle> triangles(order.size());
  for (std::size_t k = 0; k < order.size(); ++k) triangles[order[k].second] = sorted[k];
  ShadingChunk shading = MakeShadingChunk(triangles.size());
  for (const SceneTriangle& t : triangles) AppendTriangleShading(t, shading);
  return shading;
}

}  // namespace

BuildOptions WithSceneSettings(const BuildOptions& o, const Scene& scene) {
  BuildOptions out = o;
  if (scene.resolution && !o.resolution_given) {
    out.width = (*scene.resolution)[0];
    out.height = (*scene.resolution)[1];
    LogInfo(o.input.string() + ": the scene's film gives the view " + std::to_string(out.width) + "x" +
            std::to_string(out.height) + " (--resolution overrides it)");
    if (std::uint64_t(out.width) * out.height * (out.spp + (out.adaptive_spp ? 1 : 0)) >= (1ull << 32))
      ThrowResourceLimit(o.input.string() + ": the scene's " + std::to_string(out.width) + "x" +
                         std::to_string(out.height) +
                         " film x --spp gives 2^32 or more samples; pass --resolution");
  }
  if (scene.bounces && !o.bounces_given) {
    out.bounces = *scene.bounces;
    LogInfo(o.input.string() + ": the scene's integrator gives --bounces " + std::to_string(out.bounces));
  }
  return out;
}

GeometryArchiveResult GeometryStage(const BuildOptions& o, const Scene& scene, const fs::path& temp,
                                    ArchiveWriter& writer) {
  GeometryArchiveResult out;
  Progress bar("geometry chunks", (scene.triangle_count() + o.chunk_triangles - 1) / o.chunk_triangles);
  // The chunk's two payloads, on the builder's worker threads (ChunkShading reads the triangle
  // file with pread, which is thread-safe once the import finished writing it).
  auto encode = [&](std::uint32_t, const GeometryChunk& chunk) {
    EncodedChunk payloads(2);
    payloads[0] = EncodeGeometryChunk(chunk);
    payloads[1] = EncodeShadingChunk(ChunkShading(scene, chunk));
    return payloads;
  };
  auto stream_out = [&](std::uint32_t index, const GeometryChunk& chunk, EncodedChunk&& payloads) {
    out.entries.push_back(
        writer.AddChunk(ChunkKind::kGeometry, index, payloads[0], chunk.triangles.size(), chunk.bounds));
    writer.AddChunk(ChunkKind::kShading, index, payloads[1], chunk.triangles.size());
    bar.Advance();
  };
  out.built = BuildGeometryChunks(scene, o.chunk_triangles, o.host_budget, temp, encode, stream_out);
  bar.Finish();
  const std::vector<layout::BvhNode>& top_level = out.built.top_level;
  if (!top_level.empty()) {
    std::vector<std::byte> top(top_level.size() * sizeof(layout::BvhNode));
    std::memcpy(top.data(), top_level.data(), top.size());
    writer.AddChunk(ChunkKind::kTopLevelBvh, 0, top, top_level.size(), out.built.scene_bounds);
  }
  return out;
}

LightArchiveResult LightStage(const BuildOptions& o, const Scene& scene, const WrittenChunkReader& readback,
                              std::vector<ChunkEntry> geometry_entries, const Bounds3& scene_bounds,
                              const fs::path& temp, ArchiveWriter& writer) {
  VplGenerationParams generation;
  generation.vpl_count = o.vpls;
  generation.bounces = o.bounces;
  generation.seed = o.seed;
  const WrittenGeometryChunks written_geometry(readback, std::move(geometry_entries));
  LightArchiveResult out;
  auto stream_out = [&](std::uint32_t index, const LightTree& tree) {
    const auto payload = EncodeLightTree(tree);
    Bounds3 b;
    for (std::size_t i = 0; i < tree.leaf_position.size(); i += 3) b.Extend(&tree.leaf_position[i]);
    out.entries.push_back(writer.AddChunk(ChunkKind::kLights, index, payload, tree.leaf_count(), b));
  };
  out.built = BuildLightChunks(scene, written_geometry, generation, scene_bounds, o.chunk_vpls, o.host_budget,
                               temp, stream_out);
  const LightStageResult& lights = out.built;
  if (lights.top_level.root != layout::kInvalidIndex)
    writer.AddChunk(ChunkKind::kTopLevelLightTree, 0, EncodeLightTree(lights.top_level), out.entries.size(),
                    lights.morton_bounds);
  return out;
}

namespace {

// The entries of `kind`, by id 0..n-1 (ids must be exactly that).
std::vector<ChunkEntry> EntriesById(std::span<const ChunkEntry> entries, ChunkKind kind,
                                    const std::string& name) {
  std::vector<ChunkEntry> out;
  for (const ChunkEntry& e : entries)
    if (e.kind == kind) out.push_back(e);
  std::sort(out.begin(), out.end(), [](const ChunkEntry& a, const ChunkEntry& b) { return a.id < b.id; });
  for (std::size_t i = 0; i < out.size(); ++i)
    if (out[i].id != i)
      ThrowBadInput(name + ": the " + ChunkKindName(kind) + " chunk ids are not 0.." +
                    std::to_string(out.size() - 1) + " (chunk " + std::to_string(out[i].id) +
                    " at byte offset " + std::to_string(out[i].header_offset()) + ")");
  return out;
}

const ChunkEntry* FindEntry(std::span<const ChunkEntry> entries, ChunkKind kind, std::uint64_t id) {
  for (const ChunkEntry& e : entries)
    if (e.kind == kind && e.id == id) return &e;
  return nullptr;
}

}  // namespace

ArchiveScene ReadArchiveScene(std::span<const ChunkEntry> entries, const WrittenChunkReader& chunks,
                              const std::string& name, const TextureStore* written) {
  ArchiveScene s;
  const ChunkEntry* materials = FindEntry(entries, ChunkKind::kMaterials, 0);
  if (!materials) ThrowBadInput(name + ": the archive has no materials chunk");
  s.materials = DecodeMaterials(chunks.Read(*materials), chunks.Where(*materials));

  s.geometry = EntriesById(entries, ChunkKind::kGeometry, name);
  for (const ChunkEntry& g : s.geometry) {
    const ChunkEntry* shading = FindEntry(entries, ChunkKind::kShading, g.id);
    if (!shading)
      ThrowUnsupported(name + ": geometry chunk " + std::to_string(g.id) +
                       " has no shading chunk (the archive was written before format 1.3, which stores "
                       "the triangles' shading normals): run ooc-prep build again to add views to it");
    if (shading->item_count != g.item_count)
      ThrowBadInput(chunks.Where(*shading) + ": holds " + std::to_string(shading->item_count) +
                    " triangles' records, its geometry chunk " + std::to_string(g.item_count));
    s.shading.push_back(*shading);
    s.chunk_bounds.push_back(g.bounds);
    s.chunk_bytes.push_back(g.payload_bytes);
  }
  if (!s.geometry.empty()) {
    const ChunkEntry* top = FindEntry(entries, ChunkKind::kTopLevelBvh, 0);
    if (!top) ThrowBadInput(name + ": the archive has geometry chunks but no top-level BVH");
    const std::vector<std::byte> bytes = chunks.Read(*top);
    if (bytes.size() % sizeof(layout::BvhNode) != 0 ||
        bytes.size() / sizeof(layout::BvhNode) != top->item_count)
      ThrowBadInput(chunks.Where(*top) + ": " + std::to_string(bytes.size()) + " bytes are not " +
                    std::to_string(top->item_count) + " BVH nodes");
    s.top_level.resize(top->item_count);
    std::memcpy(s.top_level.data(), bytes.data(), bytes.size());
  }

  s.lights = EntriesById(entries, ChunkKind::kLights, name);
  for (const ChunkEntry& l : s.lights) {
    // The header alone gives the root; the light chunk cache checks it against the whole tree
    // it loads (and validates), so it is read here without the rest of the payload.
    const std::vector<std::byte> head = chunks.ReadPrefix(l, sizeof(layout::LightTreeHeader));
    if (head.size() < sizeof(layout::LightTreeHeader))
      ThrowBadInput(chunks.Where(l) + ": light-tree payload of " + std::to_string(head.size()) +
                    " bytes is smaller than its 64-byte header");
    layout::LightTreeHeader h;
    std::memcpy(&h, head.data(), sizeof h);
    s.light_roots.push_back(h.root);
    s.light_vpls.push_back(l.item_count);
  }
  if (!s.lights.empty()) {
    const ChunkEntry* top = FindEntry(entries, ChunkKind::kTopLevelLightTree, 0);
    if (!top) ThrowBadInput(name + ": the archive has light chunks but no top-level light tree");
    s.top_level_lights = DecodeLightTree(chunks.Read(*top), chunks.Where(*top));
  }
  // The textures give the albedo at the new samples (their texture colours), as the imported
  // scene's did in the build (which passes that store: its chunks encode it texel for texel).
  if (written) {
    s.textures = *written;  // shares the images
    return s;
  }
  s.textures = ReadTextureStore(
      entries, [&](const ChunkEntry& e) { return chunks.Read(e); },
      [&](const ChunkEntry& e) { return chunks.Where(e); }, name, s.materials.size());
  return s;
}

std::uint64_t HostBudgetAfterTextures(std::uint64_t host_budget, const TextureStore& textures,
                                      const std::string& rest) {
  const std::uint64_t bytes = textures.bytes();
  if (bytes == 0) return host_budget;
  const std::uint64_t floor = host_budget / 4;
  const std::uint64_t left = host_budget - std::min(bytes, host_budget - floor);
  const std::string what = std::to_string(textures.image_count()) + " texture image(s) decode to " +
                           FormatBytes(bytes) + " (" + std::to_string(bytes) + " B)";
  if (bytes > host_budget - floor)
    LogWarn(what + ", more than 3/4 of --host-budget " + FormatBytes(host_budget) +
            ": they stay in memory beside the " + FormatBytes(left) + " left to " + rest +
            ", so the command needs about " + FormatBytes(bytes + left) +
            "; raise --host-budget or use smaller textures");
  else
    LogInfo(what + "; " + FormatBytes(left) + " of --host-budget remain for " + rest);
  return left;
}

}  // namespace ooc::prep
