// PNG and JPEG decoding through stb_image (Debian's libstb, the decoder tinygltf uses too), with
// the checks untrusted images need before any texel is decoded: the format by its signature and
// the size from the header (texture_store.h).
#include <stb_image.h>

#include <cstring>
#include <limits>
#include <memory>
#include <string>

#include "import_common.h"
#include "ooc/format/error.h"
#include "ooc/prep/import/texture_store.h"

namespace ooc::prep {
namespace {

bool IsPng(std::span<const unsigned char> b) {
  static const unsigned char kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  return b.size() >= 8 && std::memcmp(b.data(), kSignature, 8) == 0;
}
bool IsJpeg(std::span<const unsigned char> b) {
  return b.size() >= 3 && b[0] == 0xFF && b[1] == 0xD8 && b[2] == 0xFF;
}

struct StbFree {
  void operator()(unsigned char* p) const { stbi_image_free(p); }
};

}  // namespace

TextureImage DecodeTextureBytes(std::span<const unsigned char> bytes, const std::string& name,
                                TextureEncoding encoding) {
  if (bytes.empty()) ThrowBadInput(name + ": empty file, not an image");
  const bool png = IsPng(bytes), jpeg = IsJpeg(bytes);
  if (!png && !jpeg)
    ThrowUnsupported(name + ": not a PNG or JPEG image (textures are read from PNG and JPEG files)");
  const char* format = png ? "PNG" : "JPEG";
  if (bytes.size() > std::size_t(std::numeric_limits<int>::max()))
    ThrowUnsupported(name + ": " + format + " files of 2 GiB or more are not supported");
  // A PNG's size is in its first chunk (IHDR: big-endian width and height at bytes 16 and 20):
  // read here, because stb_image refuses images over 2^30 bytes with a generic "unknown image
  // type" that would not say what is wrong.
  if (png && bytes.size() >= 24 && std::memcmp(bytes.data() + 12, "IHDR", 4) == 0) {
    auto be32 = [&](std::size_t at) {
      return std::uint32_t(bytes[at]) << 24 | std::uint32_t(bytes[at + 1]) << 16 |
             std::uint32_t(bytes[at + 2]) << 8 | std::uint32_t(bytes[at + 3]);
    };
    const std::uint32_t pw = be32(16), ph = be32(20);
    if (pw > kMaxTextureSide || ph > kMaxTextureSide)
      ThrowUnsupported(name + ": PNG image of " + std::to_string(pw) + "x" + std::to_string(ph) +
                       " texels; textures may be at most " + std::to_string(kMaxTextureSide) + " on a side");
  }
  int w = 0, h = 0, channels = 0;
  if (!stbi_info_from_memory(bytes.data(), int(bytes.size()), &w, &h, &channels))
    ThrowBadInput(name + ": cannot read the " + format + " header: " + stbi_failure_reason());
  if (w <= 0 || h <= 0)
    ThrowBadInput(name + ": " + format + " header gives an empty image (" + std::to_string(w) + "x" +
                  std::to_string(h) + ")");
  if (std::uint32_t(w) > kMaxTextureSide || std::uint32_t(h) > kMaxTextureSide)
    ThrowUnsupported(name + ": " + format + " image of " + std::to_string(w) + "x" + std::to_string(h) +
                     " texels; textures may be at most " + std::to_string(kMaxTextureSide) + " on a side");
  int dw = 0, dh = 0, dc = 0;
  std::unique_ptr<unsigned char, StbFree> texels(
      stbi_load_from_memory(bytes.data(), int(bytes.size()), &dw, &dh, &dc, 3));
  if (!texels) ThrowBadInput(name + ": cannot decode the " + format + " image: " + stbi_failure_reason());
  if (dw != w || dh != h)
    ThrowBadInput(name + ": the " + format + " image decoded to " + std::to_string(dw) + "x" +
                  std::to_string(dh) + " texels, its header says " + std::to_string(w) + "x" +
                  std::to_string(h));
  TextureImage image;
  image.width = std::uint32_t(w);
  image.height = std::uint32_t(h);
  image.encoding = encoding;
  image.name = name.substr(0, kMaxTextureNameBytes);
  image.texels.assign(texels.get(), texels.get() + 3 * std::size_t(w) * std::size_t(h));
  return image;
}

TextureImage DecodeTextureFile(const std::filesystem::path& path, TextureEncoding encoding) {
  const std::vector<unsigned char> bytes = detail::ReadWholeFile(path);
  return DecodeTextureBytes(bytes, path.string(), encoding);
}

}  // namespace ooc::prep
