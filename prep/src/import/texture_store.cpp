// The texture store and its lookup: wrap, filter, sRGB decode, the sample's texture colour, and
// the archive's texture chunks (texture_store.h).
#include "ooc/prep/import/texture_store.h"

#include <algorithm>
#include <cmath>
#include <set>
#include <string>

#include "ooc/format/archive.h"
#include "ooc/format/error.h"
#include "ooc/format/rgb9e5.h"

namespace ooc::prep {
namespace {

// The inverse sRGB curve of every 8-bit value, and value / 255 for linear images.
struct DecodeTables {
  float srgb[256], linear[256];
  DecodeTables() {
    for (int i = 0; i < 256; ++i) {
      const double c = i / 255.0;
      srgb[i] = float(c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4));
      linear[i] = float(c);
    }
  }
};
const DecodeTables& Tables() {
  static const DecodeTables tables;
  return tables;
}

// Texel index i (any integer) folded into [0, n) by the wrap mode.
std::int64_t WrapIndex(std::int64_t i, std::int64_t n, TextureWrap wrap) {
  switch (wrap) {
    case TextureWrap::kClampToEdge:
      return std::clamp<std::int64_t>(i, 0, n - 1);
    case TextureWrap::kMirroredRepeat: {
      std::int64_t p = i % (2 * n);
      if (p < 0) p += 2 * n;
      return p < n ? p : 2 * n - 1 - p;
    }
    case TextureWrap::kRepeat:
      break;
  }
  std::int64_t p = i % n;
  return p < 0 ? p + n : p;
}

// An image-space coordinate brought into a range of a few periods without changing which
// texels it reads, so that the texel index of any finite coordinate fits an int64: one period
// is one image for repeat, two for mirrored repeat; beyond [-1, 2] clamping reads the edge.
double Reduce(double u, TextureWrap wrap) {
  if (!std::isfinite(u)) return 0.0;
  switch (wrap) {
    case TextureWrap::kClampToEdge:
      return std::clamp(u, -1.0, 2.0);
    case TextureWrap::kMirroredRepeat:
      return u - 2.0 * std::floor(u / 2.0);
    case TextureWrap::kRepeat:
      break;
  }
  return u - std::floor(u);
}

glm::vec3 Texel(const TextureImage& image, const float* decode, std::int64_t x, std::int64_t y) {
  const std::uint8_t* t = &image.texels[3 * (std::size_t(y) * image.width + std::size_t(x))];
  return glm::vec3(decode[t[0]], decode[t[1]], decode[t[2]]);
}

}  // namespace

float SrgbToLinear(std::uint8_t value) { return Tables().srgb[value]; }

glm::vec2 TransformUv(const std::array<float, 6>& t, glm::vec2 uv) {
  return glm::vec2(t[0] * uv.x + t[1] * uv.y + t[2], t[3] * uv.x + t[4] * uv.y + t[5]);
}

glm::vec3 SampleTexture(const TextureImage& image, const TextureSampler& sampler, glm::vec2 uv) {
  const float* decode = image.encoding == TextureEncoding::kSrgb ? Tables().srgb : Tables().linear;
  const std::int64_t w = image.width, h = image.height;
  const double u = Reduce(uv.x, sampler.wrap_s), v = Reduce(uv.y, sampler.wrap_t);
  if (sampler.nearest) {
    const auto x = WrapIndex(std::int64_t(std::floor(u * double(w))), w, sampler.wrap_s);
    const auto y = WrapIndex(std::int64_t(std::floor(v * double(h))), h, sampler.wrap_t);
    return Texel(image, decode, x, y);
  }
  // Texel centres at (i + 0.5) / w: the four texels around the point, weighted by distance.
  const double x = u * double(w) - 0.5, y = v * double(h) - 0.5;
  const double x0 = std::floor(x), y0 = std::floor(y);
  const float fx = float(x - x0), fy = float(y - y0);
  const std::int64_t xa = WrapIndex(std::int64_t(x0), w, sampler.wrap_s);
  const std::int64_t xb = WrapIndex(std::int64_t(x0) + 1, w, sampler.wrap_s);
  const std::int64_t ya = WrapIndex(std::int64_t(y0), h, sampler.wrap_t);
  const std::int64_t yb = WrapIndex(std::int64_t(y0) + 1, h, sampler.wrap_t);
  const glm::vec3 top = Texel(image, decode, xa, ya) * (1.0f - fx) + Texel(image, decode, xb, ya) * fx;
  const glm::vec3 bottom = Texel(image, decode, xa, yb) * (1.0f - fx) + Texel(image, decode, xb, yb) * fx;
  return top * (1.0f - fy) + bottom * fy;
}

std::uint64_t DistinctTextureBytes(std::initializer_list<const TextureStore*> stores) {
  std::set<const TextureImage*> seen;
  std::uint64_t bytes = 0;
  for (const TextureStore* store : stores)
    for (std::uint32_t i = 0; i < store->image_count(); ++i)
      if (seen.insert(&store->image(i)).second) bytes += store->image(i).bytes();
  return bytes;
}

std::uint32_t TextureStore::AddImage(TextureImage image) {
  OOC_CHECK(image.width >= 1 && image.width <= kMaxTextureSide && image.height >= 1 &&
            image.height <= kMaxTextureSide && image.texels.size() == 3ull * image.width * image.height);
  if (image.name.size() > kMaxTextureNameBytes) image.name.resize(kMaxTextureNameBytes);
  bytes_ += image.bytes();
  images_.push_back(std::make_shared<const TextureImage>(std::move(image)));
  return std::uint32_t(images_.size() - 1);
}

void TextureStore::Bind(const TextureBinding& b) {
  OOC_CHECK(b.texture < images_.size());
  for (float t : b.transform) OOC_CHECK(std::isfinite(t));
  if (b.material >= base_color_.size()) base_color_.resize(std::size_t(b.material) + 1, -1);
  std::int64_t& slot = base_color_[b.material];
  if (slot >= 0) {
    bindings_[std::size_t(slot)] = b;
  } else {
    slot = std::int64_t(bindings_.size());
    bindings_.push_back(b);
  }
}

void TextureStore::BindBaseColorFile(std::uint32_t material, const std::filesystem::path& path,
                                     const TextureSampler& sampler, const std::array<float, 6>& transform,
                                     TextureEncoding encoding) {
  const auto key = std::make_pair(path.lexically_normal().string(), encoding);
  auto it = file_images_.find(key);
  if (it == file_images_.end())
    it = file_images_.emplace(key, AddImage(DecodeTextureFile(path, encoding))).first;
  TextureBinding b;
  b.material = material;
  b.slot = TextureSlot::kBaseColor;
  b.texture = it->second;
  b.sampler = sampler;
  b.transform = transform;
  Bind(b);
}

bool TextureStore::HasBaseColor(std::uint32_t material) const {
  return material < base_color_.size() && base_color_[material] >= 0;
}

glm::vec3 TextureStore::BaseColorAt(std::uint32_t material, glm::vec2 uv) const {
  if (!HasBaseColor(material)) return glm::vec3(1.0f);
  const TextureBinding& b = bindings_[std::size_t(base_color_[material])];
  return SampleTexture(*images_[b.texture], b.sampler, TransformUv(b.transform, uv));
}

glm::vec3 TextureStore::AlbedoAt(const layout::Material& m, std::uint32_t material, glm::vec2 uv) const {
  return glm::vec3(m.diffuse[0], m.diffuse[1], m.diffuse[2]) * BaseColorAt(material, uv);
}

glm::vec2 InterpolateUv(const glm::vec2 (&uv)[3], float b1, float b2) {
  return (1.0f - b1 - b2) * uv[0] + b1 * uv[1] + b2 * uv[2];
}

std::uint32_t SampleTextureColor(const TextureStore& textures, std::uint32_t material,
                                 const glm::vec2 (&uv)[3], float b1, float b2) {
  const glm::vec3 c = textures.BaseColorAt(material, InterpolateUv(uv, b1, b2));
  return EncodeRgb9e5(c.x, c.y, c.z);
}

void WriteTextureChunks(const TextureStore& textures, ArchiveWriter& writer) {
  if (textures.empty()) return;
  for (std::uint32_t i = 0; i < textures.image_count(); ++i) {
    const TextureImage& image = textures.image(i);
    writer.AddChunk(ChunkKind::kTexture, i, EncodeTextureImage(image),
                    std::uint64_t(image.width) * image.height);
  }
  writer.AddChunk(ChunkKind::kMaterialTextures, 0, EncodeMaterialTextures(textures.bindings()),
                  textures.bindings().size());
}

TextureStore ReadTextureStore(std::span<const ChunkEntry> entries,
                              const std::function<std::vector<std::byte>(const ChunkEntry&)>& read,
                              const std::function<std::string(const ChunkEntry&)>& where,
                              const std::string& name, std::uint64_t material_count) {
  TextureStore store;
  std::vector<const ChunkEntry*> images;
  const ChunkEntry* table = nullptr;
  for (const ChunkEntry& e : entries) {
    if (e.kind == ChunkKind::kTexture) images.push_back(&e);
    if (e.kind == ChunkKind::kMaterialTextures && e.id == 0) table = &e;
  }
  std::sort(images.begin(), images.end(),
            [](const ChunkEntry* a, const ChunkEntry* b) { return a->id < b->id; });
  for (std::size_t k = 0; k < images.size(); ++k) {
    if (images[k]->id != k)
      ThrowBadInput(name + ": " + std::to_string(images.size()) + " texture chunks, but none has id " +
                    std::to_string(k) + " (ids must be 0..n-1)");
    store.AddImage(DecodeTextureImage(read(*images[k]), where(*images[k])));
  }
  if (!table) {
    if (!images.empty())
      ThrowBadInput(name + ": texture chunks without the material_textures chunk that binds them");
    return store;
  }
  for (const TextureBinding& b :
       DecodeMaterialTextures(read(*table), material_count, images.size(), where(*table)))
    store.Bind(b);
  return store;
}

TextureStore ReadTextureStore(const ArchiveReader& archive, std::uint64_t material_count) {
  std::vector<ChunkEntry> entries;
  for (std::size_t i = 0; i < archive.chunk_count(); ++i) entries.push_back(archive.entry(i));
  return ReadTextureStore(
      entries, [&](const ChunkEntry& e) { return archive.ReadChunk(std::size_t(&e - entries.data())); },
      [&](const ChunkEntry& e) { return archive.Where(std::size_t(&e - entries.data())); }, archive.name(),
      material_count);
}

}  // namespace ooc::prep
