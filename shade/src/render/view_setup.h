// Opening one view of an archive for Render and Plan: its manifest entry, chunks, graph and blocks.
#pragma once

#include <cstddef>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "ooc/format/archive.h"
#include "ooc/format/chunks.h"
#include "ooc/format/graph.h"
#include "ooc/format/manifest.h"
#include "ooc/format/view_chunk.h"
#include "ooc/shade/render/render_options.h"

namespace ooc::shade::detail {

// The entry of view `name` in `manifest` (validated, as ReadManifest returns it). Throws
// kBadArguments naming the views the archive has when there is none of that name; `where` names
// the archive.
ManifestView FindView(const nlohmann::json& manifest, const std::string& name, const std::string& where);

// A view with everything the archive and its graph file say about it, checked against each
// other (sample materials, submatrix light blocks, the graph's submatrix count).
struct OpenedView {
  ArchiveReader archive;
  nlohmann::json manifest;
  ManifestView entry;
  std::size_t view_index = 0;  // the view chunk's archive entry
  ViewChunk view;
  std::vector<layout::Material> materials;
  Graph graph;
  std::size_t geometry_chunk_count = 0;
  std::vector<std::size_t> light_block_entry;                // per light block: archive entry
  std::vector<std::vector<std::size_t>> mesh_block_entries;  // per mesh block: its geometry entries
};

// Opens options.archive and reads options.view. Throws kBadInput for a missing or inconsistent
// chunk or graph file, kBadArguments for an unknown view.
OpenedView OpenView(const RenderOptions& options);

}  // namespace ooc::shade::detail
