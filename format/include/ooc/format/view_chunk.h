// The payloads of a view chunk (kView) and of mesh blocks (kMeshBlock); light blocks are
// light trees (chunks.h). Bytes are specified in docs/format.md.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "ooc/format/layout.h"

namespace ooc {

// One view: its surface samples in sample-tree order and the submatrices of its light
// transport matrix (PARTITIONMATRIX's output after PACKCHUNKINTOBLOCK).
struct ViewChunk {
  std::uint32_t width = 0, height = 0, spp = 0;
  std::uint32_t max_cut_size = 0;  // the cut size each submatrix's state was budgeted for
  std::vector<layout::SurfaceSample> samples;
  std::vector<layout::SubmatrixRecord> submatrices;
};
std::vector<std::byte> EncodeViewChunk(const ViewChunk& view);
// Validates counts, sample ranges (inside the sample array), pixels (inside width × height)
// and finite sample fields. Safe on untrusted input; throws Error(kBadInput) naming `where`.
ViewChunk DecodeViewChunk(std::span<const std::byte> payload, const std::string& where);

// A mesh block: the geometry chunks it references (blocks reference chunks, DESIGN §4.7).
struct MeshBlock {
  std::vector<std::uint32_t> chunks;  // indices into the archive's geometry chunks
};
std::vector<std::byte> EncodeMeshBlock(const MeshBlock& block);
// `geometry_chunk_count` bounds the chunk indices.
MeshBlock DecodeMeshBlock(std::span<const std::byte> payload, std::uint32_t geometry_chunk_count,
                          const std::string& where);

}  // namespace ooc
