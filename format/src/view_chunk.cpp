// The view chunk and mesh block payloads: encoders and validating decoders (view_chunk.h).
#include "ooc/format/view_chunk.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <cstring>

#include "ooc/format/error.h"

namespace ooc {
namespace {

// View payload: a 48-byte header (format 1.0 wrote the first 32 bytes and zeros after them),
// then the sample array at payload offset 256, then the submatrix array at the next multiple
// of layout::kArrayAlignment.
struct ViewHeader {
  std::uint32_t magic;  // "VIEW"
  std::uint32_t width, height, spp;
  std::uint32_t sample_count, submatrix_count;
  std::uint32_t max_cut_size;
  std::uint32_t omitted_fields;  // kViewOmits* (reserved, zero, in format 1.0)
  float eye[3];                  // with kViewOmitsWo; zero otherwise
  std::uint32_t sample_arrays;   // kView* array bits (reserved, zero, before format 1.3)
};
static_assert(sizeof(ViewHeader) == kViewHeaderBytes && offsetof(ViewHeader, omitted_fields) == 28 &&
              offsetof(ViewHeader, eye) == 32 && offsetof(ViewHeader, sample_arrays) == 44);
constexpr std::uint32_t kViewMagic = 0x57454956u;       // "VIEW" little-endian
constexpr std::uint32_t kMeshBlockMagic = 0x4B4C424Du;  // "MBLK"
constexpr std::uint64_t kSamplesAt = layout::kArrayAlignment;
static_assert(kSamplesAt >= sizeof(ViewHeader));
// The record without wo: SurfaceSample's first 32 bytes (position, material, normal, pixel),
// then weight.
constexpr std::size_t kWeightOffset = offsetof(layout::SurfaceSample, weight);
static_assert(offsetof(layout::SurfaceSample, wo) == 32 && kWeightOffset == 44);

std::uint64_t AlignUp(std::uint64_t x) {
  const std::uint64_t a = layout::kArrayAlignment;
  return (x + a - 1) / a * a;
}

template <class T>
void Append(std::vector<std::byte>& out, std::size_t at, const T* data, std::size_t count) {
  if (count) std::memcpy(out.data() + at, data, sizeof(T) * count);
}

bool Finite3(const float v[3]) { return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]); }

std::string Hex(std::uint32_t v) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%x", v);
  return buf;
}

// Where the submatrix array and the texture colours start and where the payload ends for these
// counts. Counts are 32-bit and records at most 48 bytes, so no sum here can overflow 64 bits.
struct ViewExtent {
  std::uint64_t submatrices_at, texture_color_at, end;
};
ViewExtent ExtentOf(std::uint64_t samples, std::uint64_t submatrices, std::size_t record,
                    std::uint32_t sample_arrays) {
  const std::uint64_t subs_at = AlignUp(kSamplesAt + record * samples);
  const std::uint64_t subs_end = subs_at + sizeof(layout::SubmatrixRecord) * submatrices;
  if (!(sample_arrays & kViewTextureColor)) return {subs_at, 0, subs_end};
  const std::uint64_t tex_at = AlignUp(subs_end);
  return {subs_at, tex_at, tex_at + 4 * samples};
}

// The header checks DecodeViewChunk and DecodeViewChunkHeader share.
ViewHeader CheckedHeader(std::span<const std::byte> head, std::uint64_t payload_bytes,
                         const std::string& where) {
  auto fail = [&](const std::string& what) -> ViewHeader { ThrowBadInput(where + ": view: " + what); };
  ViewHeader h;
  if (head.size() < sizeof h || payload_bytes < sizeof h)
    return fail("payload is " + std::to_string(std::min<std::uint64_t>(head.size(), payload_bytes)) +
                " bytes, shorter than its " + std::to_string(sizeof h) +
                "-byte header at payload byte offset 0");
  std::memcpy(&h, head.data(), sizeof h);
  if (h.magic != kViewMagic) return fail("bad magic at payload byte offset 0 (expected \"VIEW\")");
  if (h.width == 0 || h.height == 0 || h.spp == 0)
    return fail("zero width, height or spp (header at payload byte offsets 4..15)");
  if (const std::uint32_t unknown = h.omitted_fields & ~kKnownViewOmittedFields)
    ThrowUnsupported(where + ": view: omitted_fields " + Hex(h.omitted_fields) +
                     " at payload byte offset 28 leaves out " + "sample fields " + Hex(unknown) +
                     " that this build cannot rebuild (written by a newer ooc-prep?)");
  if (const std::uint32_t unknown = h.sample_arrays & ~kKnownViewSampleArrays)
    ThrowUnsupported(where + ": view: sample_arrays " + Hex(h.sample_arrays) + " at payload byte offset 44 " +
                     "names per-sample arrays " + Hex(unknown) +
                     " that this build does not know (written by a newer ooc-prep?)");
  if ((h.omitted_fields & kViewOmitsWo) && !Finite3(h.eye))
    return fail("eye at payload byte offset 32 is not finite (needed to rebuild the samples' wo)");
  const std::size_t record = StoredSampleBytes(h.omitted_fields);
  const ViewExtent x = ExtentOf(h.sample_count, h.submatrix_count, record, h.sample_arrays);
  if (x.end != payload_bytes) {
    const bool textured = (h.sample_arrays & kViewTextureColor) != 0;
    return fail(std::to_string(h.sample_count) + " samples of " + std::to_string(record) +
                " B at payload byte offset " + std::to_string(kSamplesAt) + " and " +
                std::to_string(h.submatrix_count) + " submatrices of 16 B at payload byte offset " +
                std::to_string(x.submatrices_at) +
                (textured ? " and their texture colours of 4 B at payload byte offset " +
                                std::to_string(x.texture_color_at)
                          : std::string()) +
                " end at byte offset " + std::to_string(x.end) + ", but the payload is " +
                std::to_string(payload_bytes) + " bytes (" +
                (payload_bytes < x.end ? "truncated, or " : "trailing bytes, or ") + "omitted_fields " +
                Hex(h.omitted_fields) + " at payload byte offset 28" +
                (textured ? " or sample_arrays " + Hex(h.sample_arrays) + " at payload byte offset 44"
                          : std::string()) +
                " does not describe the arrays)");
  }
  return h;
}

}  // namespace

std::size_t StoredSampleBytes(std::uint32_t omitted_fields) {
  OOC_CHECK((omitted_fields & ~kKnownViewOmittedFields) == 0);
  return (omitted_fields & kViewOmitsWo) ? kSampleWithoutWoBytes : kFullSampleBytes;
}

std::vector<std::string> StoredSampleFields(std::uint32_t omitted_fields) {
  OOC_CHECK((omitted_fields & ~kKnownViewOmittedFields) == 0);
  std::vector<std::string> names = {"position", "material", "normal", "pixel"};
  if (!(omitted_fields & kViewOmitsWo)) names.push_back("wo");
  names.push_back("weight");
  return names;
}

std::vector<std::byte> EncodeViewChunk(const ViewChunk& view) {
  const bool omit_wo = (view.omitted_fields & kViewOmitsWo) != 0;
  OOC_CHECK(!omit_wo || Finite3(view.eye.data()));
  OOC_CHECK(view.texture_color.empty() || view.texture_color.size() == view.samples.size());
  const std::uint32_t sample_arrays = view.texture_color.empty() ? 0u : kViewTextureColor;
  ViewHeader h{kViewMagic,
               view.width,
               view.height,
               view.spp,
               std::uint32_t(view.samples.size()),
               std::uint32_t(view.submatrices.size()),
               view.max_cut_size,
               view.omitted_fields,
               {0, 0, 0},
               sample_arrays};
  if (omit_wo) std::memcpy(h.eye, view.eye.data(), sizeof h.eye);
  const std::size_t record = StoredSampleBytes(view.omitted_fields);
  const ViewExtent x = ExtentOf(view.samples.size(), view.submatrices.size(), record, sample_arrays);
  std::vector<std::byte> out(x.end);
  std::memcpy(out.data(), &h, sizeof h);
  if (omit_wo) {
    for (std::size_t i = 0; i < view.samples.size(); ++i) {
      std::byte* r = out.data() + kSamplesAt + record * i;
      std::memcpy(r, &view.samples[i], 32);
      std::memcpy(r + 32, &view.samples[i].weight, 4);
    }
  } else {
    Append(out, kSamplesAt, view.samples.data(), view.samples.size());
  }
  Append(out, x.submatrices_at, view.submatrices.data(), view.submatrices.size());
  Append(out, x.texture_color_at, view.texture_color.data(), view.texture_color.size());
  return out;
}

ViewChunkHeader DecodeViewChunkHeader(std::span<const std::byte> head, std::uint64_t payload_bytes,
                                      const std::string& where) {
  const ViewHeader h = CheckedHeader(head, payload_bytes, where);
  ViewChunkHeader v;
  v.width = h.width;
  v.height = h.height;
  v.spp = h.spp;
  v.max_cut_size = h.max_cut_size;
  v.sample_count = h.sample_count;
  v.submatrix_count = h.submatrix_count;
  v.omitted_fields = h.omitted_fields;
  v.sample_arrays = h.sample_arrays;
  if (h.omitted_fields & kViewOmitsWo) v.eye = {h.eye[0], h.eye[1], h.eye[2]};
  return v;
}

ViewChunk DecodeViewChunk(std::span<const std::byte> p, const std::string& where) {
  auto fail = [&](const std::string& what) -> ViewChunk { ThrowBadInput(where + ": view: " + what); };
  const ViewHeader h = CheckedHeader(p, p.size(), where);
  const bool omit_wo = (h.omitted_fields & kViewOmitsWo) != 0;
  const std::size_t record = StoredSampleBytes(h.omitted_fields);
  const ViewExtent x = ExtentOf(h.sample_count, h.submatrix_count, record, h.sample_arrays);
  ViewChunk v;
  v.width = h.width;
  v.height = h.height;
  v.spp = h.spp;
  v.max_cut_size = h.max_cut_size;
  v.omitted_fields = h.omitted_fields;
  if (omit_wo) v.eye = {h.eye[0], h.eye[1], h.eye[2]};
  v.samples.resize(h.sample_count);
  v.submatrices.resize(h.submatrix_count);
  if (omit_wo) {
    for (std::size_t i = 0; i < v.samples.size(); ++i) {
      const std::byte* r = p.data() + kSamplesAt + record * i;
      layout::SurfaceSample& s = v.samples[i];
      std::memcpy(&s, r, 32);
      std::memcpy(&s.weight, r + 32, 4);
    }
  } else if (h.sample_count) {
    std::memcpy(v.samples.data(), p.data() + kSamplesAt, record * h.sample_count);
  }
  if (h.submatrix_count)
    std::memcpy(v.submatrices.data(), p.data() + x.submatrices_at,
                sizeof(layout::SubmatrixRecord) * h.submatrix_count);
  // Every RGB9E5 word is a valid colour (non-negative, finite), so the array needs no check.
  if (h.sample_arrays & kViewTextureColor) {
    v.texture_color.resize(h.sample_count);
    if (h.sample_count)
      std::memcpy(v.texture_color.data(), p.data() + x.texture_color_at, 4 * std::size_t(h.sample_count));
  }
  const std::uint64_t pixels = std::uint64_t(h.width) * h.height;
  for (std::size_t i = 0; i < v.samples.size(); ++i) {
    auto& s = v.samples[i];
    auto at = [&] {
      return "sample " + std::to_string(i) + " at payload byte offset " +
             std::to_string(kSamplesAt + record * i);
    };
    if (s.pixel >= pixels) return fail(at() + ": pixel out of range");
    if (!Finite3(s.position) || !Finite3(s.normal) || (!omit_wo && !Finite3(s.wo)) ||
        !std::isfinite(s.weight))
      return fail(at() + ": non-finite field");
    if (omit_wo) {
      // In double, so no finite eye and position can overflow; the direction from the sample
      // toward the eye is the primary ray's reversed (exact up to rounding for a pinhole).
      const double d[3] = {double(h.eye[0]) - s.position[0], double(h.eye[1]) - s.position[1],
                           double(h.eye[2]) - s.position[2]};
      const double len = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
      for (int k = 0; k < 3; ++k) s.wo[k] = len > 0 ? float(d[k] / len) : s.normal[k];
    }
  }
  for (std::size_t i = 0; i < v.submatrices.size(); ++i) {
    const auto& m = v.submatrices[i];
    if (m.sample_first > h.sample_count || m.sample_count > h.sample_count - m.sample_first)
      return fail("submatrix " + std::to_string(i) + " at payload byte offset " +
                  std::to_string(x.submatrices_at + sizeof(layout::SubmatrixRecord) * i) +
                  ": sample range out of bounds");
  }
  return v;
}

std::vector<std::byte> EncodeMeshBlock(const MeshBlock& block) {
  const std::uint32_t head[2] = {kMeshBlockMagic, std::uint32_t(block.chunks.size())};
  std::vector<std::byte> out(sizeof head + 4 * block.chunks.size());
  std::memcpy(out.data(), head, sizeof head);
  Append(out, sizeof head, block.chunks.data(), block.chunks.size());
  return out;
}

MeshBlock DecodeMeshBlock(std::span<const std::byte> p, std::uint32_t geometry_chunk_count,
                          const std::string& where) {
  auto fail = [&](const std::string& what) -> MeshBlock { ThrowBadInput(where + ": mesh block: " + what); };
  std::uint32_t head[2];
  if (p.size() < sizeof head) return fail("payload shorter than its header");
  std::memcpy(head, p.data(), sizeof head);
  if (head[0] != kMeshBlockMagic) return fail("bad magic");
  // An empty block (no chunks) is the block of submatrices without a potential occluder.
  if (head[1] > (p.size() - sizeof head) / 4) return fail("chunk list runs past the payload");
  MeshBlock b;
  b.chunks.resize(head[1]);
  std::memcpy(b.chunks.data(), p.data() + sizeof head, 4 * std::size_t(head[1]));
  for (std::size_t i = 0; i < b.chunks.size(); ++i)
    if (b.chunks[i] >= geometry_chunk_count)
      return fail("entry " + std::to_string(i) + " names no geometry chunk");
  return b;
}

}  // namespace ooc
