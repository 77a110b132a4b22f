// The textures of an archive (format 1.3; docs/format.md §1.12 and §1.13): decoded images, one
// per ChunkKind::kTexture chunk, and one ChunkKind::kMaterialTextures chunk that binds them to
// materials with a sampler and a texture-coordinate transform. With these and the materials
// chunk, the archive alone gives the albedo of any surface point whose texture coordinates are
// known (new views of an existing archive need nothing else).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace ooc {

// The largest width or height an image may have (the importers refuse larger ones up front,
// before decoding; the decoder refuses them in an archive).
inline constexpr std::uint32_t kMaxTextureSide = 16384;
// The longest source name an image carries (for messages).
inline constexpr std::uint32_t kMaxTextureNameBytes = 4096;

// How the texel bytes encode colour: linear (value / 255), or the sRGB transfer curve, which
// readers decode to linear before filtering (glTF base colour textures, 8-bit colour maps).
enum class TextureEncoding : std::uint32_t { kLinear = 0, kSrgb = 1 };

// A decoded image (ChunkKind::kTexture payload): RGB, 8 bits per channel, rows top to bottom
// (texel (0, 0) is the image's top-left corner, texture coordinate (0, 0) in image space).
struct TextureImage {
  std::uint32_t width = 0, height = 0;
  TextureEncoding encoding = TextureEncoding::kSrgb;
  std::string name;                  // the source file or glTF image, for messages
  std::vector<std::uint8_t> texels;  // 3 × width × height
  std::uint64_t bytes() const { return texels.size(); }
};
// Precondition (OOC_CHECK): 1 <= width, height <= kMaxTextureSide, texels.size() == 3 w h, name
// at most kMaxTextureNameBytes.
std::vector<std::byte> EncodeTextureImage(const TextureImage& image);
// Throws Error(kBadInput) naming `where` and the payload byte offset, or Error(kUnsupported)
// for an unknown texel format or encoding. Safe on untrusted input.
TextureImage DecodeTextureImage(std::span<const std::byte> payload, const std::string& where);

// How texture coordinates outside [0, 1] map to texels (glTF samplers' wrapS / wrapT).
enum class TextureWrap : std::uint32_t { kRepeat = 0, kClampToEdge = 1, kMirroredRepeat = 2 };

struct TextureSampler {
  TextureWrap wrap_s = TextureWrap::kRepeat;  // along the image's width (u)
  TextureWrap wrap_t = TextureWrap::kRepeat;  // along its height (v)
  bool nearest = false;                       // nearest texel instead of bilinear filtering
};

// What a bound texture modulates. kBaseColor multiplies the material's diffuse colour
// (layout::Material::diffuse is the factor, the texture the per-point variation).
enum class TextureSlot : std::uint32_t { kBaseColor = 0 };

// One row of the kMaterialTextures table. `transform` maps a surface point's stored texture
// coordinates (a glTF TEXCOORD_n, an OBJ vt) to image space (u right, v down, [0, 1]² the whole
// image): u' = t[0] u + t[1] v + t[2], v' = t[3] u + t[4] v + t[5]. It carries
// KHR_texture_transform and, for OBJ, the flip of v (OBJ's v points up) and map_Kd's -o / -s.
struct TextureBinding {
  std::uint32_t material = 0;
  TextureSlot slot = TextureSlot::kBaseColor;
  std::uint32_t texture = 0;  // id of its kTexture chunk
  TextureSampler sampler;
  std::array<float, 6> transform{1, 0, 0, 0, 1, 0};
};
// Precondition (OOC_CHECK): finite transforms.
std::vector<std::byte> EncodeMaterialTextures(std::span<const TextureBinding> bindings);
// Checks every row against the archive's `material_count` materials and `texture_count` images:
// material and texture in range, a known slot and sampler, a finite transform, each (material,
// slot) at most once. Throws Error(kBadInput) naming `where` and the byte offset. Safe on
// untrusted input.
std::vector<TextureBinding> DecodeMaterialTextures(std::span<const std::byte> payload,
                                                   std::uint64_t material_count, std::uint64_t texture_count,
                                                   const std::string& where);

}  // namespace ooc
