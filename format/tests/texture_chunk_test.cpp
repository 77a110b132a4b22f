// The texture chunks (kTexture, kMaterialTextures; docs/format.md §1.12–1.13) and RGB9E5: round
// trips, every truncated prefix rejected, and every field a hostile archive could set wrongly.
#include "ooc/format/texture_chunk.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>

#include "ooc/format/archive.h"
#include "ooc/format/error.h"
#include "ooc/format/rgb9e5.h"
#include "test_data.h"

namespace ooc {
namespace {

using test::ExpectError;

TextureImage MakeImage(std::uint32_t w, std::uint32_t h, std::string name) {
  TextureImage image;
  image.width = w;
  image.height = h;
  image.encoding = TextureEncoding::kSrgb;
  image.name = std::move(name);
  for (std::uint32_t i = 0; i < 3 * w * h; ++i) image.texels.push_back(std::uint8_t(i * 7 + 3));
  return image;
}

template <class T>
void StoreAt(std::vector<std::byte>& b, std::size_t at, T v) {
  std::memcpy(b.data() + at, &v, sizeof v);
}

TEST(TextureChunk, ImageRoundTripsWithItsLayout) {
  for (const auto& [w, h, name] :
       {std::tuple{1u, 1u, std::string()}, std::tuple{5u, 3u, std::string("a.png")},
        std::tuple{64u, 64u, std::string(300, 'n')}}) {
    const TextureImage image = MakeImage(w, h, name);
    const auto bytes = EncodeTextureImage(image);
    const std::size_t texels_at = (32 + name.size() + 255) / 256 * 256;
    ASSERT_EQ(bytes.size(), texels_at + 3 * w * h);
    EXPECT_EQ(std::memcmp(bytes.data(), "TEXR", 4), 0);
    std::uint32_t field;
    std::memcpy(&field, bytes.data() + 24, 4);
    EXPECT_EQ(field, texels_at);
    const TextureImage d = DecodeTextureImage(bytes, "t");
    EXPECT_EQ(d.width, w);
    EXPECT_EQ(d.height, h);
    EXPECT_EQ(d.encoding, TextureEncoding::kSrgb);
    EXPECT_EQ(d.name, name);
    EXPECT_EQ(d.texels, image.texels);
    EXPECT_EQ(EncodeTextureImage(d), bytes);
  }
}

TEST(TextureChunk, ImageDecoderRejectsEveryPrefixAndEveryLie) {
  const auto good = EncodeTextureImage(MakeImage(7, 5, "x.jpg"));
  for (std::size_t n = 0; n < good.size(); ++n)
    EXPECT_THROW(DecodeTextureImage(std::span(good.data(), n), "t"), Error) << n;
  auto with = [&](std::size_t at, std::uint32_t v) {
    std::vector<std::byte> b = good;
    StoreAt(b, at, v);
    return b;
  };
  ExpectError([&] { DecodeTextureImage(with(0, 0), "t"); }, ExitCode::kBadInput, {"t: texture: bad magic"});
  ExpectError([&] { DecodeTextureImage(with(4, 0), "t"); }, ExitCode::kBadInput,
              {"0x5", "each side must be"});
  ExpectError([&] { DecodeTextureImage(with(8, kMaxTextureSide + 1), "t"); }, ExitCode::kBadInput,
              {"7x16385"});
  ExpectError([&] { DecodeTextureImage(with(4, 8), "t"); }, ExitCode::kBadInput, {"but the payload is"});
  ExpectError([&] { DecodeTextureImage(with(12, 2), "t"); }, ExitCode::kUnsupported, {"texel format 2"});
  ExpectError([&] { DecodeTextureImage(with(16, 2), "t"); }, ExitCode::kUnsupported, {"encoding 2"});
  ExpectError([&] { DecodeTextureImage(with(20, kMaxTextureNameBytes + 1), "t"); }, ExitCode::kBadInput,
              {"name of 4097 bytes"});
  ExpectError([&] { DecodeTextureImage(with(20, 300), "t"); }, ExitCode::kBadInput, {"texels_offset"});
  ExpectError([&] { DecodeTextureImage(with(24, 512), "t"); }, ExitCode::kBadInput, {"texels_offset 512"});
  std::vector<std::byte> longer = good;
  longer.push_back(std::byte{0});
  ExpectError([&] { DecodeTextureImage(longer, "t"); }, ExitCode::kBadInput, {"but the payload is"});
  // The sides are bounded before they are multiplied: no overflow reaches the size check.
  ExpectError([&] { DecodeTextureImage(with(4, 0xFFFFFFFFu), "t"); }, ExitCode::kBadInput, {"each side"});
}

std::vector<TextureBinding> MakeBindings() {
  std::vector<TextureBinding> b(3);
  b[0] = {0,
          TextureSlot::kBaseColor,
          1,
          {TextureWrap::kRepeat, TextureWrap::kClampToEdge, false},
          {2, 0, 0.5f, 0, -2, 1}};
  b[1] = {4,
          TextureSlot::kBaseColor,
          0,
          {TextureWrap::kMirroredRepeat, TextureWrap::kRepeat, true},
          {0.5f, 0.25f, 0, -0.25f, 0.5f, 1}};
  b[2] = {2, TextureSlot::kBaseColor, 1, {}, {1, 0, 0, 0, 1, 0}};
  return b;
}

TEST(TextureChunk, MaterialTexturesRoundTrip) {
  const std::vector<TextureBinding> in = MakeBindings();
  const auto bytes = EncodeMaterialTextures(in);
  ASSERT_EQ(bytes.size(), 16u + 48u * in.size());
  std::uint32_t sampler;
  std::memcpy(&sampler, bytes.data() + 16 + 48 + 12, 4);
  EXPECT_EQ(sampler, 2u | 0u << 2 | 16u);  // mirrored s, repeat t, nearest
  const auto out = DecodeMaterialTextures(bytes, 5, 2, "m");
  ASSERT_EQ(out.size(), in.size());
  for (std::size_t i = 0; i < in.size(); ++i) {
    EXPECT_EQ(out[i].material, in[i].material);
    EXPECT_EQ(out[i].texture, in[i].texture);
    EXPECT_EQ(out[i].sampler.wrap_s, in[i].sampler.wrap_s);
    EXPECT_EQ(out[i].sampler.wrap_t, in[i].sampler.wrap_t);
    EXPECT_EQ(out[i].sampler.nearest, in[i].sampler.nearest);
    EXPECT_EQ(out[i].transform, in[i].transform);
  }
  EXPECT_EQ(EncodeMaterialTextures(out), bytes);
  EXPECT_TRUE(DecodeMaterialTextures(EncodeMaterialTextures({}), 0, 0, "m").empty());
}

TEST(TextureChunk, MaterialTexturesDecoderRejectsWhatTheArchiveCannotHold) {
  const auto good = EncodeMaterialTextures(MakeBindings());
  for (std::size_t n = 0; n < good.size(); ++n)
    EXPECT_THROW(DecodeMaterialTextures(std::span(good.data(), n), 5, 2, "m"), Error) << n;
  auto with = [&](std::size_t at, auto v) {
    std::vector<std::byte> b = good;
    StoreAt(b, at, v);
    return b;
  };
  const std::size_t row1 = 16 + 48;
  ExpectError([&] { DecodeMaterialTextures(good, 4, 2, "m"); }, ExitCode::kBadInput,
              {"record 1 at payload byte offset 64: material 4 of 4"});
  ExpectError([&] { DecodeMaterialTextures(good, 5, 1, "m"); }, ExitCode::kBadInput,
              {"texture 1", "1 texture chunk"});
  ExpectError([&] { DecodeMaterialTextures(with(0, 0u), 5, 2, "m"); }, ExitCode::kBadInput, {"bad magic"});
  ExpectError([&] { DecodeMaterialTextures(with(4, 4u), 5, 2, "m"); }, ExitCode::kBadInput, {"4 records"});
  ExpectError([&] { DecodeMaterialTextures(with(8, 40u), 5, 2, "m"); }, ExitCode::kBadInput,
              {"record size 40"});
  ExpectError([&] { DecodeMaterialTextures(with(row1 + 4, 1u), 5, 2, "m"); }, ExitCode::kBadInput,
              {"unknown slot 1"});
  ExpectError([&] { DecodeMaterialTextures(with(row1 + 12, 3u), 5, 2, "m"); }, ExitCode::kBadInput,
              {"unknown sampler bits 3"});
  ExpectError([&] { DecodeMaterialTextures(with(row1 + 12, 32u), 5, 2, "m"); }, ExitCode::kBadInput,
              {"unknown sampler bits 32"});
  ExpectError(
      [&] { DecodeMaterialTextures(with(row1 + 20, std::numeric_limits<float>::quiet_NaN()), 5, 2, "m"); },
      ExitCode::kBadInput, {"non-finite transform"});
  ExpectError([&] { DecodeMaterialTextures(with(row1, 0u), 5, 2, "m"); }, ExitCode::kBadInput,
              {"material 0 has this slot twice"});
}

TEST(TextureChunk, ArchiveKindsAreNamedAndRead) {
  test::TempDir dir;
  {
    ArchiveWriter w = ArchiveWriter::Create(dir / "t.ooc");
    w.AddChunk(ChunkKind::kTexture, 0, EncodeTextureImage(MakeImage(4, 2, "a.png")), 8);
    w.AddChunk(ChunkKind::kMaterialTextures, 0, EncodeMaterialTextures(MakeBindings()), 3);
    w.Finish();
  }
  const ArchiveReader r = ArchiveReader::Open(dir / "t.ooc");
  EXPECT_EQ(ChunkKindName(r.entry(0).kind), "texture");
  EXPECT_EQ(ChunkKindName(r.entry(1).kind), "material_textures");
  EXPECT_EQ(DecodeTextureImage(r.ReadChunk(ChunkKind::kTexture, 0), r.Where(0)).name, "a.png");
}

TEST(Rgb9e5, ExactValuesAndTheDocumentedErrorBound) {
  float rgb[3];
  DecodeRgb9e5(EncodeRgb9e5(1, 1, 1), rgb);
  EXPECT_EQ(rgb[0], 1.0f);  // untextured samples scale their colour by exactly 1
  EXPECT_EQ(rgb[2], 1.0f);
  EXPECT_EQ(EncodeRgb9e5(0, 0, 0), 0u);
  EXPECT_EQ(EncodeRgb9e5(-1, std::numeric_limits<float>::quiet_NaN(), 0), 0u);
  DecodeRgb9e5(EncodeRgb9e5(1e9f, 0.5f, 0), rgb);
  EXPECT_EQ(rgb[0], kRgb9e5Max);
  DecodeRgb9e5(EncodeRgb9e5(0.25f, 0.5f, 0.125f), rgb);
  EXPECT_EQ(rgb[0], 0.25f);
  EXPECT_EQ(rgb[1], 0.5f);
  EXPECT_EQ(rgb[2], 0.125f);
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  for (int i = 0; i < 100000; ++i) {
    const float in[3] = {u(rng), u(rng) * u(rng), u(rng) * 0.01f};
    DecodeRgb9e5(EncodeRgb9e5(in[0], in[1], in[2]), rgb);
    const float largest = std::max({in[0], in[1], in[2]});
    for (int k = 0; k < 3; ++k) ASSERT_LE(std::abs(rgb[k] - in[k]), largest / 512.0f) << in[k];
  }
}

}  // namespace
}  // namespace ooc
