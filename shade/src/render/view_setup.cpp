// Opening one view of an archive: its manifest entry, view chunk, materials, graph file and blocks.
#include "view_setup.h"

#include <filesystem>

#include "ooc/format/error.h"
#include "ooc/format/manifest.h"

namespace ooc::shade::detail {
namespace {

namespace fs = std::filesystem;

// The view chunk, the materials its samples name and the view's graph file, each checked
// against the others before anything is sized from them.
void ReadViewAndGraph(const RenderOptions& o, OpenedView& v) {
  const ArchiveReader& archive = v.archive;
  const auto view_index = archive.Find(ChunkKind::kView, v.entry.view_chunk);
  if (!view_index)
    ThrowBadInput(archive.name() + ": the manifest names view chunk " + std::to_string(v.entry.view_chunk) +
                  ", which is missing");
  v.view_index = *view_index;
  v.view = DecodeViewChunk(archive.ReadChunk(*view_index), archive.Where(*view_index));
  const auto materials_index = archive.Find(ChunkKind::kMaterials, 0);
  if (!materials_index) ThrowBadInput(archive.name() + ": no materials chunk");
  v.materials = DecodeMaterials(archive.ReadChunk(*materials_index), archive.Where(*materials_index));
  for (const auto& s : v.view.samples)
    if ((s.material & layout::kSampleMaterialMask) >= v.materials.size())
      ThrowBadInput(archive.Where(*view_index) + ": a sample names material " +
                    std::to_string(s.material & layout::kSampleMaterialMask) + " of " +
                    std::to_string(v.materials.size()));
  const fs::path graph_path = fs::path(o.archive).parent_path() / v.entry.graph_file;
  if (!o.opened)
    v.graph = ReadGraphFile(graph_path);
  else if (o.opened->graph)
    v.graph = ReadGraphFd(o.opened->graph.get(), graph_path.string());
  else
    ThrowBadInput(o.opened->graph_error);
  if (v.graph.submatrix_count != v.view.submatrices.size())
    ThrowBadInput(graph_path.string() + ": " + std::to_string(v.graph.submatrix_count) +
                  " submatrices, but the view has " + std::to_string(v.view.submatrices.size()));
}

// Light blocks and mesh blocks by id, with the geometry chunks each mesh block names: what the
// scheduler loads for a vertex.
void FindBlocks(OpenedView& v) {
  const ArchiveReader& archive = v.archive;
  const std::vector<std::size_t> geometry = archive.FindAll(ChunkKind::kGeometry);
  v.geometry_chunk_count = geometry.size();
  std::vector<std::size_t> geometry_by_id(geometry.size());
  for (std::size_t e : geometry) {
    const auto id = archive.entry(e).id;
    if (id >= geometry.size()) ThrowBadInput(archive.Where(e) + ": geometry chunk ids are not 0..n-1");
    geometry_by_id[id] = e;
  }
  // The view's own blocks: the manifest's count from its light_block_first and mesh_block_first
  // (0 but for views added to a finished archive, whose blocks follow the other views').
  for (std::uint64_t b = 0; b < v.entry.light_blocks; ++b) {
    const auto e = archive.Find(ChunkKind::kLightBlock, v.entry.light_block_first + b);
    if (!e) break;  // a submatrix that names it is refused below
    v.light_block_entry.push_back(*e);
  }
  for (const auto& m : v.view.submatrices)
    if (m.light_block >= v.light_block_entry.size())
      ThrowBadInput(archive.Where(v.view_index) + ": a submatrix names light block " +
                    std::to_string(m.light_block) + ", which is missing");
  v.mesh_block_entries.resize(v.graph.mesh_block_count);
  for (std::uint32_t j = 0; j < v.graph.mesh_block_count; ++j) {
    const auto e = archive.Find(ChunkKind::kMeshBlock, v.entry.mesh_block_first + j);
    if (!e)
      ThrowBadInput(archive.name() + ": mesh block " + std::to_string(v.entry.mesh_block_first + j) +
                    " is missing");
    const MeshBlock mb =
        DecodeMeshBlock(archive.ReadChunk(*e), std::uint32_t(geometry.size()), archive.Where(*e));
    for (std::uint32_t c : mb.chunks) v.mesh_block_entries[j].push_back(geometry_by_id[c]);
  }
}

}  // namespace

ManifestView FindView(const nlohmann::json& manifest, const std::string& name, const std::string& where) {
  if (auto entry = FindManifestView(manifest, name)) return *entry;
  std::string names;
  for (const ManifestView& v : ManifestViews(manifest)) names += (names.empty() ? "" : ", ") + v.name;
  if (names.empty()) names = "none";
  ThrowBadArguments(where + ": no view '" + name + "' (the archive has: " + names + ")");
}

OpenedView OpenView(const RenderOptions& options) {
  OpenedView v{.archive = options.opened
                              ? ArchiveReader::FromFd(options.opened->archive.get(), options.archive.string())
                              : ArchiveReader::Open(options.archive)};
  v.manifest = ReadManifest(v.archive);
  v.entry = FindView(v.manifest, options.view, v.archive.name());
  if (options.opened && options.opened->view_chunk && *options.opened->view_chunk != v.entry.view_chunk)
    ThrowBadInput(v.archive.name() + ": view '" + options.view +
                  "' was replaced (ooc-prep view --replace) after the job was posted; post it again");
  ReadViewAndGraph(options, v);
  FindBlocks(v);
  return v;
}

}  // namespace ooc::shade::detail
