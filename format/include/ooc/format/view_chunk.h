// The payloads of a view chunk (kView) and of mesh blocks (kMeshBlock); light blocks are
// light trees (chunks.h). Bytes are specified in docs/format.md.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "ooc/format/layout.h"

namespace ooc {

// Sample fields a view chunk may leave out of its sample array (the view header's
// omitted_fields word, format 1.1; docs/format.md §1.10). A field is left out when no kernel
// the scene calls for reads it; the decoder rebuilds it, so every consumer sees the
// full 48-byte layout::SurfaceSample.
//   kViewOmitsWo: no wo (36-byte records); rebuilt as normalize(eye - position), exact for the
//   pinhole camera whose primary rays all start at `eye`. Only the glossy lobe reads wo.
inline constexpr std::uint32_t kViewOmitsWo = 1u;
inline constexpr std::uint32_t kKnownViewOmittedFields = kViewOmitsWo;
inline constexpr std::size_t kFullSampleBytes = sizeof(layout::SurfaceSample);  // 48
inline constexpr std::size_t kSampleWithoutWoBytes = 36;

// Per-sample arrays a view chunk may carry after its submatrix array, each at the next
// layout::kArrayAlignment boundary (the header's sample_arrays word, format 1.3; the reserved
// zero before, so older chunks carry none; docs/format.md §1.10).
//   kViewTextureColor: u32 texture_color[sample_count] in RGB9E5 (rgb9e5.h): the linear RGB
//   the sample's base colour texture multiplies its material's diffuse colour by, (1, 1, 1)
//   on a material without one. Present when some sample lies on a textured material; the
//   kernels read it only when the `textures` effect is simulated.
inline constexpr std::uint32_t kViewTextureColor = 1u;
inline constexpr std::uint32_t kKnownViewSampleArrays = kViewTextureColor;

// One view: its surface samples in sample-tree order and the submatrices of its light
// transport matrix (PARTITIONMATRIX's output after PACKCHUNKINTOBLOCK).
struct ViewChunk {
  std::uint32_t width = 0, height = 0, spp = 0;
  std::uint32_t max_cut_size = 0;     // the cut size each submatrix's state was budgeted for
  std::uint32_t omitted_fields = 0;   // kViewOmits* bits: what the encoding leaves out
  std::array<float, 3> eye{0, 0, 0};  // where the primary rays start; stored with kViewOmitsWo
  std::vector<layout::SurfaceSample> samples;
  std::vector<layout::SubmatrixRecord> submatrices;
  // kViewTextureColor: one RGB9E5 word per sample (in sample order), or empty for none.
  std::vector<std::uint32_t> texture_color;
};

// Bytes of one stored sample record for an omitted_fields word (48, or 36 without wo).
// Precondition: no unknown bit (OOC_CHECK).
std::size_t StoredSampleBytes(std::uint32_t omitted_fields);
// Names of the stored sample fields in record order: "position", "material", "normal",
// "pixel", "wo", "weight" less the omitted ones. Precondition: no unknown bit (OOC_CHECK).
std::vector<std::string> StoredSampleFields(std::uint32_t omitted_fields);

// Writes the samples with the fields view.omitted_fields leaves out dropped (their values in
// view.samples are ignored), and texture_color when it is not empty. Preconditions
// (OOC_CHECK): omitted_fields has no unknown bit; eye is finite when wo is omitted;
// texture_color is empty or has one word per sample.
std::vector<std::byte> EncodeViewChunk(const ViewChunk& view);
// Validates the header (magic, resolution, omitted_fields, sample_arrays), that the payload is
// exactly as long as its counts, encoding and arrays imply, sample ranges (inside the sample array), pixels
// (inside width × height) and finite sample fields, then expands the samples to
// layout::SurfaceSample (an omitted wo rebuilt from eye; at the eye itself, the normal).
// Safe on untrusted input; throws Error(kBadInput) naming `where` and the payload byte offset,
// or Error(kUnsupported) for an omitted-field or sample-array bit this build does not know.
ViewChunk DecodeViewChunk(std::span<const std::byte> payload, const std::string& where);

// What a view chunk's header says, for readers that do not need the samples (inspect).
struct ViewChunkHeader {
  std::uint32_t width = 0, height = 0, spp = 0, max_cut_size = 0;
  std::uint32_t sample_count = 0, submatrix_count = 0;
  std::uint32_t omitted_fields = 0;
  std::uint32_t sample_arrays = 0;  // kView* array bits (kViewTextureColor)
  std::array<float, 3> eye{0, 0, 0};
};
// Bytes of the view header; a payload's first this-many bytes are enough for DecodeViewChunkHeader.
inline constexpr std::size_t kViewHeaderBytes = 48;
// Parses the first kViewHeaderBytes of a view payload of `payload_bytes` bytes (as its index
// entry says) and checks the header the way DecodeViewChunk does, including that the counts
// imply exactly payload_bytes; the samples are not read. Safe on untrusted input; throws
// Error(kBadInput) / Error(kUnsupported) naming `where`.
ViewChunkHeader DecodeViewChunkHeader(std::span<const std::byte> head, std::uint64_t payload_bytes,
                                      const std::string& where);

// A mesh block: the geometry chunks it references (blocks reference chunks instead of
// copying them, so a chunk in several blocks is stored once).
struct MeshBlock {
  std::vector<std::uint32_t> chunks;  // indices into the archive's geometry chunks
};
std::vector<std::byte> EncodeMeshBlock(const MeshBlock& block);
// `geometry_chunk_count` bounds the chunk indices.
MeshBlock DecodeMeshBlock(std::span<const std::byte> payload, std::uint32_t geometry_chunk_count,
                          const std::string& where);

}  // namespace ooc
