// libFuzzer target: the archive reader and every typed chunk decoder on arbitrary bytes.
// Seed it with tests/data/golden.ooc (CONTRIBUTING.md). The fuzz build skips checksum
// comparisons (bytes.h kVerifyChecksums) so mutations reach the index and payload checks.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <span>

#include "ooc/format/archive.h"
#include "ooc/format/chunks.h"
#include "ooc/format/error.h"
#include "ooc/format/manifest.h"
#include "ooc/format/shading_chunk.h"
#include "ooc/format/view_chunk.h"

namespace {

// Whatever a decoder accepts must satisfy its encoder's preconditions (the encoders abort
// otherwise) and decode again to the same arrays.
void DecodeChunk(const ooc::ArchiveReader& r, std::size_t i) {
  const std::vector<std::byte> payload = r.ReadChunk(i);
  const std::string where = r.Where(i);
  switch (r.entry(i).kind) {
    case ooc::ChunkKind::kGeometry: {
      const ooc::GeometryChunk g = ooc::DecodeGeometryChunk(payload, where);
      const ooc::GeometryChunk again = ooc::DecodeGeometryChunk(ooc::EncodeGeometryChunk(g), where);
      if (again.refs != g.refs || again.nodes.size() != g.nodes.size()) std::abort();
      break;
    }
    case ooc::ChunkKind::kLights:
    case ooc::ChunkKind::kTopLevelLightTree:
    case ooc::ChunkKind::kLightBlock: {
      const ooc::LightTree t = ooc::DecodeLightTree(payload, where);
      const ooc::LightTree again = ooc::DecodeLightTree(ooc::EncodeLightTree(t), where);
      if (again.node_children != t.node_children || again.node_index != t.node_index) std::abort();
      break;
    }
    case ooc::ChunkKind::kMaterials: {
      const auto m = ooc::DecodeMaterials(payload, where);
      if (ooc::DecodeMaterials(ooc::EncodeMaterials(m), where).size() != m.size()) std::abort();
      break;
    }
    case ooc::ChunkKind::kManifest: {
      const nlohmann::json m = ooc::ParseManifest(payload, where);
      if (ooc::ParseManifest(ooc::EncodeManifest(m), where) != m) std::abort();
      for (const ooc::ManifestView& v : ooc::ManifestViews(m))  // the typed reader trusts the validation
        if (!ooc::FindManifestView(m, v.name)) std::abort();
      break;
    }
    case ooc::ChunkKind::kView:
      ooc::DecodeViewChunk(payload, where);
      break;
    case ooc::ChunkKind::kMeshBlock:
      ooc::DecodeMeshBlock(payload, std::uint32_t(r.FindAll(ooc::ChunkKind::kGeometry).size()), where);
      break;
    case ooc::ChunkKind::kShading: {
      const ooc::ShadingChunk s = ooc::DecodeShadingChunk(payload, where);
      if (ooc::DecodeShadingChunk(ooc::EncodeShadingChunk(s), where).values != s.values) std::abort();
      break;
    }
    default:
      break;  // opaque payloads: reading and verifying them is all there is
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const ooc::ArchiveReader r =
        ooc::ArchiveReader::FromMemory(std::as_bytes(std::span<const std::uint8_t>(data, size)), "fuzz");
    for (std::size_t i = 0; i < r.chunk_count(); ++i) {
      try {
        DecodeChunk(r, i);
      } catch (const ooc::Error&) {
      }
      if (r.Find(r.entry(i).kind, r.entry(i).id) != i) std::abort();  // the index lookup agrees
    }
  } catch (const ooc::Error&) {
  }
  return 0;
}
