// The texture and material-texture payloads: encoders and validating decoders (texture_chunk.h).
#include "ooc/format/texture_chunk.h"

#include <cmath>
#include <cstring>
#include <set>
#include <utility>

#include "bytes.h"
#include "ooc/format/error.h"
#include "ooc/format/layout.h"

namespace ooc {
namespace {

using detail::Load;
using detail::Store;

constexpr std::uint32_t kTextureMagic = 0x52584554u;           // "TEXR" little-endian
constexpr std::uint32_t kMaterialTexturesMagic = 0x5845544Du;  // "MTEX"
constexpr std::size_t kTextureHeaderBytes = 32;
constexpr std::uint32_t kTexelFormatRgb8 = 1;
constexpr std::size_t kTableHeaderBytes = 16;
constexpr std::size_t kBindingBytes = 48;

// Sampler word: bits 0-1 wrap_s, bits 2-3 wrap_t, bit 4 nearest.
constexpr std::uint32_t kSamplerNearest = 1u << 4;
constexpr std::uint32_t kKnownSamplerBits = 0x1Fu;

std::uint64_t TexelsOffset(std::uint64_t name_bytes) {
  return detail::AlignUp(kTextureHeaderBytes + name_bytes, layout::kArrayAlignment);
}

std::uint32_t SamplerWord(const TextureSampler& s) {
  return std::uint32_t(s.wrap_s) | std::uint32_t(s.wrap_t) << 2 | (s.nearest ? kSamplerNearest : 0u);
}

}  // namespace

std::vector<std::byte> EncodeTextureImage(const TextureImage& image) {
  OOC_CHECK(image.width >= 1 && image.width <= kMaxTextureSide);
  OOC_CHECK(image.height >= 1 && image.height <= kMaxTextureSide);
  OOC_CHECK(image.texels.size() == 3ull * image.width * image.height);
  OOC_CHECK(image.name.size() <= kMaxTextureNameBytes);
  const std::uint64_t at = TexelsOffset(image.name.size());
  std::vector<std::byte> out(at + image.texels.size());
  Store<std::uint32_t>(out, 0, kTextureMagic);
  Store<std::uint32_t>(out, 4, image.width);
  Store<std::uint32_t>(out, 8, image.height);
  Store<std::uint32_t>(out, 12, kTexelFormatRgb8);
  Store<std::uint32_t>(out, 16, std::uint32_t(image.encoding));
  Store<std::uint32_t>(out, 20, std::uint32_t(image.name.size()));
  Store<std::uint32_t>(out, 24, std::uint32_t(at));
  if (!image.name.empty())
    std::memcpy(out.data() + kTextureHeaderBytes, image.name.data(), image.name.size());
  std::memcpy(out.data() + at, image.texels.data(), image.texels.size());
  return out;
}

TextureImage DecodeTextureImage(std::span<const std::byte> p, const std::string& where) {
  auto fail = [&](const std::string& what) -> TextureImage { ThrowBadInput(where + ": texture: " + what); };
  if (p.size() < kTextureHeaderBytes)
    return fail("payload of " + std::to_string(p.size()) + " bytes is shorter than its 32-byte header");
  if (Load<std::uint32_t>(p, 0) != kTextureMagic)
    return fail("bad magic at payload byte offset 0 (expected \"TEXR\")");
  TextureImage image;
  image.width = Load<std::uint32_t>(p, 4);
  image.height = Load<std::uint32_t>(p, 8);
  const std::uint32_t format = Load<std::uint32_t>(p, 12), encoding = Load<std::uint32_t>(p, 16);
  const std::uint32_t name_bytes = Load<std::uint32_t>(p, 20), texels_at = Load<std::uint32_t>(p, 24);
  if (image.width == 0 || image.height == 0 || image.width > kMaxTextureSide ||
      image.height > kMaxTextureSide)
    return fail(std::to_string(image.width) + "x" + std::to_string(image.height) +
                " at payload byte offset 4: each side must be 1.." + std::to_string(kMaxTextureSide));
  if (format != kTexelFormatRgb8)
    ThrowUnsupported(where + ": texture: texel format " + std::to_string(format) +
                     " at payload byte offset 12 is not RGB8 (1); written by a newer ooc-prep?");
  if (encoding > std::uint32_t(TextureEncoding::kSrgb))
    ThrowUnsupported(where + ": texture: encoding " + std::to_string(encoding) +
                     " at payload byte offset 16 is neither linear (0) nor sRGB (1)");
  image.encoding = TextureEncoding(encoding);
  if (name_bytes > kMaxTextureNameBytes)
    return fail("name of " + std::to_string(name_bytes) + " bytes at payload byte offset 20 (at most " +
                std::to_string(kMaxTextureNameBytes) + ")");
  const std::uint64_t texel_bytes = 3ull * image.width * image.height;
  if (texels_at != TexelsOffset(name_bytes))
    return fail("texels_offset " + std::to_string(texels_at) + " at payload byte offset 24 (expected " +
                std::to_string(TexelsOffset(name_bytes)) + ")");
  if (p.size() != texels_at + texel_bytes)
    return fail(std::to_string(image.width) + "x" + std::to_string(image.height) +
                " RGB8 texels at payload byte offset " + std::to_string(texels_at) + " end at byte offset " +
                std::to_string(texels_at + texel_bytes) + ", but the payload is " + std::to_string(p.size()) +
                " bytes");
  image.name.assign(reinterpret_cast<const char*>(p.data()) + kTextureHeaderBytes, name_bytes);
  image.texels.resize(texel_bytes);
  std::memcpy(image.texels.data(), p.data() + texels_at, texel_bytes);
  return image;
}

std::vector<std::byte> EncodeMaterialTextures(std::span<const TextureBinding> bindings) {
  std::vector<std::byte> out(kTableHeaderBytes + kBindingBytes * bindings.size());
  Store<std::uint32_t>(out, 0, kMaterialTexturesMagic);
  Store<std::uint32_t>(out, 4, std::uint32_t(bindings.size()));
  Store<std::uint32_t>(out, 8, std::uint32_t(kBindingBytes));
  for (std::size_t i = 0; i < bindings.size(); ++i) {
    const TextureBinding& b = bindings[i];
    const std::size_t at = kTableHeaderBytes + kBindingBytes * i;
    Store<std::uint32_t>(out, at + 0, b.material);
    Store<std::uint32_t>(out, at + 4, std::uint32_t(b.slot));
    Store<std::uint32_t>(out, at + 8, b.texture);
    Store<std::uint32_t>(out, at + 12, SamplerWord(b.sampler));
    for (int k = 0; k < 6; ++k) {
      OOC_CHECK(std::isfinite(b.transform[k]));
      Store<float>(out, at + 16 + 4 * k, b.transform[k]);
    }
  }
  return out;
}

std::vector<TextureBinding> DecodeMaterialTextures(std::span<const std::byte> p, std::uint64_t material_count,
                                                   std::uint64_t texture_count, const std::string& where) {
  auto fail = [&](const std::string& what) -> std::vector<TextureBinding> {
    ThrowBadInput(where + ": material textures: " + what);
  };
  if (p.size() < kTableHeaderBytes)
    return fail("payload of " + std::to_string(p.size()) + " bytes is shorter than its 16-byte header");
  if (Load<std::uint32_t>(p, 0) != kMaterialTexturesMagic)
    return fail("bad magic at payload byte offset 0 (expected \"MTEX\")");
  const std::uint32_t count = Load<std::uint32_t>(p, 4), record = Load<std::uint32_t>(p, 8);
  if (record != kBindingBytes)
    return fail("record size " + std::to_string(record) + " at payload byte offset 8 (expected 48)");
  if ((p.size() - kTableHeaderBytes) / kBindingBytes != count ||
      (p.size() - kTableHeaderBytes) % kBindingBytes)
    return fail(std::to_string(count) + " records of 48 B after the header need " +
                std::to_string(kTableHeaderBytes + kBindingBytes * std::uint64_t(count)) +
                " bytes, but the payload is " + std::to_string(p.size()));
  std::vector<TextureBinding> out(count);
  std::set<std::pair<std::uint32_t, std::uint32_t>> seen;
  for (std::size_t i = 0; i < count; ++i) {
    const std::size_t at = kTableHeaderBytes + kBindingBytes * i;
    const std::string row = "record " + std::to_string(i) + " at payload byte offset " + std::to_string(at);
    TextureBinding& b = out[i];
    b.material = Load<std::uint32_t>(p, at);
    const std::uint32_t slot = Load<std::uint32_t>(p, at + 4);
    b.texture = Load<std::uint32_t>(p, at + 8);
    const std::uint32_t sampler = Load<std::uint32_t>(p, at + 12);
    if (b.material >= material_count)
      return fail(row + ": material " + std::to_string(b.material) + " of " + std::to_string(material_count));
    if (slot != std::uint32_t(TextureSlot::kBaseColor))
      return fail(row + ": unknown slot " + std::to_string(slot));
    b.slot = TextureSlot(slot);
    if (b.texture >= texture_count)
      return fail(row + ": texture " + std::to_string(b.texture) + ", but the archive has " +
                  std::to_string(texture_count) + " texture chunk(s)");
    const std::uint32_t wrap_s = sampler & 3u, wrap_t = (sampler >> 2) & 3u;
    if ((sampler & ~kKnownSamplerBits) || wrap_s > 2 || wrap_t > 2)
      return fail(row + ": unknown sampler bits " + std::to_string(sampler));
    b.sampler = {TextureWrap(wrap_s), TextureWrap(wrap_t), (sampler & kSamplerNearest) != 0};
    for (int k = 0; k < 6; ++k) {
      b.transform[k] = Load<float>(p, at + 16 + 4 * k);
      if (!std::isfinite(b.transform[k])) return fail(row + ": non-finite transform");
    }
    if (!seen.emplace(b.material, slot).second)
      return fail(row + ": material " + std::to_string(b.material) + " has this slot twice");
  }
  return out;
}

}  // namespace ooc
