// The scene stages of `ooc-prep build` (stages.h): import, then the geometry and the light
// halves of the archive, each streaming its chunks into the archive as they are built.
#include "stages.h"

#include <cstring>
#include <utility>

#include "ooc/format/chunks.h"
#include "ooc/format/error.h"
#include "ooc/format/log.h"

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
  const ImportOptions import{o.defines};
  Scene scene = o.stream_import ? ImportSceneStreamed(o.input, temp / "triangles.bin", import)
                                : ImportScene(o.input, import);
  const Camera camera = ResolveCamera(scene.camera, o.camera);
  LogInfo("imported " + o.input.string() + ": " + std::to_string(scene.triangle_count()) + " triangles, " +
          std::to_string(scene.materials.size()) + " materials, " + std::to_string(scene.lights.size()) +
          " punctual lights");
  return {std::move(scene), camera};
}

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
                                    PrimaryVisibility& primary_visibility, ArchiveWriter& writer) {
  GeometryArchiveResult out;
  Progress bar("geometry chunks", (scene.triangle_count() + o.chunk_triangles - 1) / o.chunk_triangles);
  auto stream_out = [&](std::uint32_t index, const GeometryChunk& chunk) {
    const auto payload = EncodeGeometryChunk(chunk);
    out.entries.push_back(
        writer.AddChunk(ChunkKind::kGeometry, index, payload, chunk.triangles.size(), chunk.bounds));
    out.chunk_bytes.push_back(payload.size());
    const auto t_trace = std::chrono::steady_clock::now();
    primary_visibility.TraceChunk(chunk);
    out.trace_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t_trace).count();
    bar.Advance();
  };
  out.built = BuildGeometryChunks(scene, o.chunk_triangles, o.host_budget, temp, stream_out);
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
    out.roots.push_back(tree.root);
  };
  out.built = BuildLightChunks(scene, written_geometry, generation, scene_bounds, o.chunk_vpls, o.host_budget,
                               temp, stream_out);
  const LightStageResult& lights = out.built;
  if (lights.top_level.root != layout::kInvalidIndex)
    writer.AddChunk(ChunkKind::kTopLevelLightTree, 0, EncodeLightTree(lights.top_level), out.entries.size(),
                    lights.morton_bounds);
  return out;
}

}  // namespace ooc::prep
