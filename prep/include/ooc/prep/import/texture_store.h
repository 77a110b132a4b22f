// The textures of a scene: decoded images and the bindings that put them on materials, and the
// one lookup every albedo goes through (TextureStore::AlbedoAt / BaseColorAt): the surface
// samples of a view (SampleTextureColor) and every bounce of prep's light paths. A store is
// built by the importers (BindBaseColorFile, AddImage + Bind) or read back from an archive's
// texture chunks (ReadTextureStore), so a view added to an existing archive computes the same
// albedos as the build did.
//
// Image space: u to the right, v down, [0, 1]² the whole image, texel (i, j) centred at
// ((i + 0.5) / width, (j + 0.5) / height) — glTF's convention. Stored texture coordinates reach
// it through the binding's affine transform. Filtering is bilinear in linear RGB (sRGB texels
// are decoded first, as Mitsuba's bitmap texture does) or nearest; wrap modes act on texel
// indices (repeat, clamp to edge, mirrored repeat), as in OpenGL and Vulkan samplers.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <glm/vec2.hpp>
#include <glm/vec3.hpp>
#include <initializer_list>
#include <map>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "ooc/format/layout.h"
#include "ooc/format/texture_chunk.h"

namespace ooc {
struct ChunkEntry;
class ArchiveReader;
class ArchiveWriter;
}  // namespace ooc

namespace ooc::prep {

inline constexpr std::array<float, 6> kIdentityUvTransform{1, 0, 0, 0, 1, 0};

class TextureStore {
 public:
  // Adds a decoded image; returns its id (its kTexture chunk id in the archive).
  // Precondition (OOC_CHECK): the image satisfies EncodeTextureImage's preconditions.
  std::uint32_t AddImage(TextureImage image);
  // Binds image b.texture to b.material's slot (replacing an earlier binding of that slot).
  // Precondition (OOC_CHECK): b.texture < image_count(), a finite transform.
  void Bind(const TextureBinding& b);
  // What an importer calls for a base colour map named by path (an OBJ map_Kd, a Mitsuba
  // bitmap): decodes the PNG or JPEG at `path` (once per path and encoding, however many
  // materials use it) and binds it to `material`. Throws as DecodeTextureFile: kBadInput naming
  // the file when it is missing or corrupt, kUnsupported for another format or a side beyond
  // kMaxTextureSide.
  void BindBaseColorFile(std::uint32_t material, const std::filesystem::path& path,
                         const TextureSampler& sampler = {},
                         const std::array<float, 6>& transform = kIdentityUvTransform,
                         TextureEncoding encoding = TextureEncoding::kSrgb);

  bool empty() const { return bindings_.empty(); }
  std::size_t image_count() const { return images_.size(); }
  const TextureImage& image(std::uint32_t id) const { return *images_.at(id); }
  std::span<const TextureBinding> bindings() const { return bindings_; }
  // Decoded texels held in memory (3 B per texel), for the host budget.
  std::uint64_t bytes() const { return bytes_; }

  // Whether `material` has a base colour texture.
  bool HasBaseColor(std::uint32_t material) const;
  // The linear RGB of `material`'s base colour texture at the stored texture coordinates `uv`
  // (transformed, wrapped and filtered as its binding says); (1, 1, 1) for a material without
  // one. Non-finite coordinates read the texel at (0, 0). Thread-safe.
  glm::vec3 BaseColorAt(std::uint32_t material, glm::vec2 uv) const;
  // The diffuse albedo at `uv`: m.diffuse (the factor) times BaseColorAt(material, uv).
  // `m` is materials[material]. Thread-safe.
  glm::vec3 AlbedoAt(const layout::Material& m, std::uint32_t material, glm::vec2 uv) const;

 private:
  std::vector<std::shared_ptr<const TextureImage>> images_;  // shared: copies of a Scene share them
  std::vector<TextureBinding> bindings_;
  std::vector<std::int64_t> base_color_;  // per material index: its binding, or -1
  std::map<std::pair<std::string, TextureEncoding>, std::uint32_t> file_images_;
  std::uint64_t bytes_ = 0;
};

// The decoded texels the stores hold between them, each image counted once however many stores
// share it (copies of a store share their images).
std::uint64_t DistinctTextureBytes(std::initializer_list<const TextureStore*> stores);

// `t` applied to `uv`: (t[0] u + t[1] v + t[2], t[3] u + t[4] v + t[5]).
glm::vec2 TransformUv(const std::array<float, 6>& t, glm::vec2 uv);
// The sRGB transfer curve's inverse (IEC 61966-2-1) for an 8-bit value.
float SrgbToLinear(std::uint8_t value);
// The linear RGB of `image` at image-space `uv` under `sampler` (the filter and wrap of
// BaseColorAt). Thread-safe.
glm::vec3 SampleTexture(const TextureImage& image, const TextureSampler& sampler, glm::vec2 uv);

// The texture coordinates at barycentrics (b1, b2) of a triangle with corners `uv`:
// (1 - b1 - b2) uv[0] + b1 uv[1] + b2 uv[2].
glm::vec2 InterpolateUv(const glm::vec2 (&uv)[3], float b1, float b2);
// A surface sample's texture colour (the view chunk's kViewTextureColor word): BaseColorAt at
// the interpolated coordinates, in RGB9E5. The one computation of a sample's texture colour
// that every way of making samples (a build, a view added later) calls.
std::uint32_t SampleTextureColor(const TextureStore& textures, std::uint32_t material,
                                 const glm::vec2 (&uv)[3], float b1, float b2);

// Writes one kTexture chunk per image (id = image id, item count = texels) and the
// kMaterialTextures chunk (id 0); nothing for a store without bindings.
void WriteTextureChunks(const TextureStore& textures, ArchiveWriter& writer);
// The store an archive's texture chunks describe, checked against its `material_count`
// materials (an archive without texture chunks gives an empty store). Throws Error(kBadInput)
// naming the chunk, as the decoders do; a texture chunk id outside 0..n-1 is kBadInput too.
TextureStore ReadTextureStore(const ArchiveReader& archive, std::uint64_t material_count);
// The same from the index entries `entries` of the archive `name`, whose payloads `read` returns
// (checksummed) and `where` names ("<path>: chunk <id> (<kind>) at byte offset <off>"): the
// archive being written (`ooc-prep build`) or appended to (`ooc-prep view`).
TextureStore ReadTextureStore(std::span<const ChunkEntry> entries,
                              const std::function<std::vector<std::byte>(const ChunkEntry&)>& read,
                              const std::function<std::string(const ChunkEntry&)>& where,
                              const std::string& name, std::uint64_t material_count);

// Decodes a PNG or JPEG image (stb_image) to RGB8: grey is expanded, alpha dropped, 16 bits per
// channel reduced to 8. The image header is read first: a side beyond kMaxTextureSide, or a
// format other than PNG and JPEG, is Error(kUnsupported) before any texel is decoded; corrupt
// data is Error(kBadInput) with the decoder's reason. Messages start with `name`. Safe on
// untrusted input.
TextureImage DecodeTextureBytes(std::span<const unsigned char> bytes, const std::string& name,
                                TextureEncoding encoding);
// Reads the file (a regular file: a FIFO is refused, not waited on) and decodes it; a missing
// or unreadable file is Error(kBadInput) "<path>: cannot open: ...".
TextureImage DecodeTextureFile(const std::filesystem::path& path, TextureEncoding encoding);

}  // namespace ooc::prep
