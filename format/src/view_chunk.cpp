#include "ooc/format/view_chunk.h"

#include <cmath>
#include <cstring>

#include "ooc/format/error.h"

namespace ooc {
namespace {

// View payload: a 32-byte header, then the sample array, then the submatrix array, each
// starting at a multiple of layout::kArrayAlignment.
struct ViewHeader {
  std::uint32_t magic;  // "VIEW"
  std::uint32_t width, height, spp;
  std::uint32_t sample_count, submatrix_count;
  std::uint32_t max_cut_size;
  std::uint32_t reserved;
};
static_assert(sizeof(ViewHeader) == 32);
constexpr std::uint32_t kViewMagic = 0x57454956u;       // "VIEW" little-endian
constexpr std::uint32_t kMeshBlockMagic = 0x4B4C424Du;  // "MBLK"

std::size_t AlignUp(std::size_t x) {
  const std::size_t a = layout::kArrayAlignment;
  return (x + a - 1) / a * a;
}

template <class T>
void Append(std::vector<std::byte>& out, std::size_t at, const T* data, std::size_t count) {
  if (count) std::memcpy(out.data() + at, data, sizeof(T) * count);
}

bool Finite3(const float v[3]) { return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]); }

}  // namespace

std::vector<std::byte> EncodeViewChunk(const ViewChunk& view) {
  ViewHeader h{kViewMagic, view.width, view.height, view.spp, std::uint32_t(view.samples.size()),
               std::uint32_t(view.submatrices.size()), view.max_cut_size, 0};
  const std::size_t samples_at = AlignUp(sizeof h);
  const std::size_t subs_at = AlignUp(samples_at + sizeof(layout::SurfaceSample) * view.samples.size());
  std::vector<std::byte> out(subs_at + sizeof(layout::SubmatrixRecord) * view.submatrices.size());
  std::memcpy(out.data(), &h, sizeof h);
  Append(out, samples_at, view.samples.data(), view.samples.size());
  Append(out, subs_at, view.submatrices.data(), view.submatrices.size());
  return out;
}

ViewChunk DecodeViewChunk(std::span<const std::byte> p, const std::string& where) {
  auto fail = [&](const std::string& what) -> ViewChunk { ThrowBadInput(where + ": view: " + what); };
  ViewHeader h;
  if (p.size() < sizeof h) return fail("payload shorter than its header");
  std::memcpy(&h, p.data(), sizeof h);
  if (h.magic != kViewMagic) return fail("bad magic");
  if (h.width == 0 || h.height == 0 || h.spp == 0) return fail("zero resolution or spp");
  const std::size_t samples_at = AlignUp(sizeof h);
  // Sizes checked by division and subtraction so no product or sum can overflow.
  if (p.size() < samples_at || h.sample_count > (p.size() - samples_at) / sizeof(layout::SurfaceSample))
    return fail("sample array runs past the payload");
  const std::size_t subs_at = AlignUp(samples_at + sizeof(layout::SurfaceSample) * std::size_t(h.sample_count));
  if (subs_at > p.size() || h.submatrix_count > (p.size() - subs_at) / sizeof(layout::SubmatrixRecord))
    return fail("submatrix array runs past the payload");
  ViewChunk v;
  v.width = h.width;
  v.height = h.height;
  v.spp = h.spp;
  v.max_cut_size = h.max_cut_size;
  v.samples.resize(h.sample_count);
  v.submatrices.resize(h.submatrix_count);
  if (h.sample_count) std::memcpy(v.samples.data(), p.data() + samples_at, sizeof(layout::SurfaceSample) * h.sample_count);
  if (h.submatrix_count)
    std::memcpy(v.submatrices.data(), p.data() + subs_at, sizeof(layout::SubmatrixRecord) * h.submatrix_count);
  const std::uint64_t pixels = std::uint64_t(h.width) * h.height;
  for (std::size_t i = 0; i < v.samples.size(); ++i) {
    const auto& s = v.samples[i];
    if (s.pixel >= pixels) return fail("sample " + std::to_string(i) + ": pixel out of range");
    if (!Finite3(s.position) || !Finite3(s.normal) || !Finite3(s.wo) || !std::isfinite(s.weight))
      return fail("sample " + std::to_string(i) + ": non-finite field");
  }
  for (std::size_t i = 0; i < v.submatrices.size(); ++i) {
    const auto& m = v.submatrices[i];
    if (m.sample_first > h.sample_count || m.sample_count > h.sample_count - m.sample_first)
      return fail("submatrix " + std::to_string(i) + ": sample range out of bounds");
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

MeshBlock DecodeMeshBlock(std::span<const std::byte> p, std::uint32_t geometry_chunk_count, const std::string& where) {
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
    if (b.chunks[i] >= geometry_chunk_count) return fail("entry " + std::to_string(i) + " names no geometry chunk");
  return b;
}

}  // namespace ooc
