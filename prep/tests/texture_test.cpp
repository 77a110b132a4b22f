// Textures in prep: the lookup (sRGB decode, wrap modes, bilinear and nearest filtering,
// coordinate transforms), PNG / JPEG decoding of untrusted files, glTF baseColorTexture with
// KHR_texture_transform and OBJ map_Kd, the archive's texture chunks read back into a store,
// the sample tree carrying the samples' texture colours, and textured albedo at VPL bounces.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "ooc/format/archive.h"
#include "ooc/format/error.h"
#include "ooc/format/rgb9e5.h"
#include "ooc/prep/build/add_view.h"
#include "ooc/prep/build/build.h"
#include "ooc/prep/geometry/embree_device.h"
#include "ooc/prep/geometry/geometry_chunks.h"
#include "ooc/prep/geometry/sbvh.h"
#include "ooc/prep/import/scene.h"
#include "ooc/prep/import/texture_store.h"
#include "ooc/prep/lights/vpl_generation.h"
#include "ooc/prep/view/primary_visibility.h"
#include "ooc/prep/view/sample_tree.h"
#include "ooc/prep/view/triangle_shading.h"

namespace ooc::prep {
namespace {

namespace fs = std::filesystem;

const fs::path kData = fs::path(OOC_SOURCE_DIR) / "prep" / "tests" / "data";

class TextureTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() / ("ooc_texture_" + std::to_string(getpid()) + "_" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path Write(const std::string& name, const std::string& bytes) const {
    const fs::path p = dir_ / name;
    std::ofstream(p, std::ios::binary).write(bytes.data(), std::streamsize(bytes.size()));
    return p;
  }
  fs::path dir_;
};

void ExpectError(const std::function<void()>& f, ExitCode code, const std::vector<std::string>& needles) {
  try {
    f();
    ADD_FAILURE() << "no error thrown";
  } catch (const Error& e) {
    EXPECT_EQ(int(e.code()), int(code)) << e.what();
    for (const std::string& n : needles)
      EXPECT_NE(std::string(e.what()).find(n), std::string::npos)
          << "message: " << e.what() << "\n missing: " << n;
  }
}

// A linear image whose texel (x, y) has red x + 1 and green y + 1 (in 1/255ths), so a nearest
// lookup names the texel it read.
TextureImage IndexImage(std::uint32_t w, std::uint32_t h) {
  TextureImage image;
  image.width = w;
  image.height = h;
  image.encoding = TextureEncoding::kLinear;
  for (std::uint32_t y = 0; y < h; ++y)
    for (std::uint32_t x = 0; x < w; ++x)
      image.texels.insert(image.texels.end(), {std::uint8_t(x + 1), std::uint8_t(y + 1), 0});
  return image;
}

// The texel (x, y) a nearest lookup at `uv` read from an IndexImage.
std::pair<int, int> TexelAt(const TextureImage& image, TextureWrap wrap, float u, float v) {
  const glm::vec3 c = SampleTexture(image, {wrap, wrap, true}, {u, v});
  return {int(std::lround(c.x * 255)) - 1, int(std::lround(c.y * 255)) - 1};
}

TEST(TextureSampling, SrgbDecodeIsTheIecCurve) {
  EXPECT_EQ(SrgbToLinear(0), 0.0f);
  EXPECT_EQ(SrgbToLinear(255), 1.0f);
  EXPECT_NEAR(SrgbToLinear(10), 10.0 / 255 / 12.92, 1e-9);  // the linear toe
  EXPECT_NEAR(SrgbToLinear(128), std::pow((128 / 255.0 + 0.055) / 1.055, 2.4), 1e-7);
  EXPECT_NEAR(SrgbToLinear(128), 0.2158605, 1e-6);
  for (int i = 1; i < 256; ++i) EXPECT_LT(SrgbToLinear(std::uint8_t(i - 1)), SrgbToLinear(std::uint8_t(i)));
}

TEST(TextureSampling, WrapModesFoldTexelIndices) {
  const TextureImage image = IndexImage(4, 2);
  using W = TextureWrap;
  // Inside the image every mode reads the same texel.
  for (W w : {W::kRepeat, W::kClampToEdge, W::kMirroredRepeat}) {
    EXPECT_EQ(TexelAt(image, w, 0.1f, 0.1f), std::make_pair(0, 0));
    EXPECT_EQ(TexelAt(image, w, 0.9f, 0.9f), std::make_pair(3, 1));
  }
  // u = 1.1 is texel 4.4: repeat -> 0, clamp -> 3, mirror -> 3; u = -0.1 (texel -0.4): 3, 0, 0.
  EXPECT_EQ(TexelAt(image, W::kRepeat, 1.1f, 0.1f).first, 0);
  EXPECT_EQ(TexelAt(image, W::kClampToEdge, 1.1f, 0.1f).first, 3);
  EXPECT_EQ(TexelAt(image, W::kMirroredRepeat, 1.1f, 0.1f).first, 3);
  EXPECT_EQ(TexelAt(image, W::kRepeat, -0.1f, 0.1f).first, 3);
  EXPECT_EQ(TexelAt(image, W::kClampToEdge, -0.1f, 0.1f).first, 0);
  EXPECT_EQ(TexelAt(image, W::kMirroredRepeat, -0.1f, 0.1f).first, 0);
  // The mirror's period is two images: 1.6 reads texel 1 (mirrored 6.4), 2.1 texel 0 again.
  EXPECT_EQ(TexelAt(image, W::kMirroredRepeat, 1.6f, 0.1f).first, 1);
  EXPECT_EQ(TexelAt(image, W::kMirroredRepeat, 2.1f, 0.1f).first, 0);
  EXPECT_EQ(TexelAt(image, W::kMirroredRepeat, -1.1f, 0.1f).first, 3);
  // v wraps the same way along the height; far coordinates and non-finite ones stay defined.
  EXPECT_EQ(TexelAt(image, W::kRepeat, 0.1f, 1.75f).second, 1);
  EXPECT_EQ(TexelAt(image, W::kRepeat, 4096.1f, 0.1f).first, 0);
  EXPECT_EQ(TexelAt(image, W::kMirroredRepeat, 4097.9f, 0.1f).first, 0);
  EXPECT_EQ(TexelAt(image, W::kClampToEdge, 1e30f, -1e30f), std::make_pair(3, 0));
  EXPECT_EQ(TexelAt(image, W::kRepeat, std::nanf(""), INFINITY), std::make_pair(0, 0));
  // The two axes take their own modes.
  const glm::vec3 c = SampleTexture(image, {W::kClampToEdge, W::kRepeat, true}, {1.1f, 1.1f});
  EXPECT_EQ(std::lround(c.x * 255) - 1, 3);
  EXPECT_EQ(std::lround(c.y * 255) - 1, 0);
}

TEST(TextureSampling, BilinearWeighsTheFourTexelsInLinearRgb) {
  const TextureImage image = IndexImage(4, 2);
  const TextureSampler repeat{}, clamp{TextureWrap::kClampToEdge, TextureWrap::kClampToEdge, false},
      mirror{TextureWrap::kMirroredRepeat, TextureWrap::kMirroredRepeat, false};
  const float t = 1.0f / 255;
  // At a texel centre, the texel itself.
  glm::vec3 c = SampleTexture(image, repeat, {0.375f, 0.25f});
  EXPECT_FLOAT_EQ(c.x, 2 * t);
  EXPECT_FLOAT_EQ(c.y, 1 * t);
  // Halfway between texel columns 1 and 2, a quarter of the way from row 0 to row 1.
  c = SampleTexture(image, repeat, {0.5f, 0.375f});
  EXPECT_FLOAT_EQ(c.x, 2.5f * t);
  EXPECT_FLOAT_EQ(c.y, 1.25f * t);
  // At the left edge (u = 0, half a texel left of column 0's centre): repeat mixes in column 3,
  // clamp and mirror read column 0 twice.
  EXPECT_FLOAT_EQ(SampleTexture(image, repeat, {0.0f, 0.25f}).x, 2.5f * t);
  EXPECT_FLOAT_EQ(SampleTexture(image, clamp, {0.0f, 0.25f}).x, 1 * t);
  EXPECT_FLOAT_EQ(SampleTexture(image, mirror, {0.0f, 0.25f}).x, 1 * t);
  // sRGB texels are decoded before they are mixed: black and white average to linear 0.5.
  TextureImage bw;
  bw.width = 2;
  bw.height = 1;
  bw.encoding = TextureEncoding::kSrgb;
  bw.texels = {0, 0, 0, 255, 255, 255};
  EXPECT_FLOAT_EQ(SampleTexture(bw, clamp, {0.5f, 0.5f}).x, 0.5f);
}

TEST(TextureSampling, StoreAppliesTheBindingTransformAndTheFactor) {
  TextureStore store;
  const std::uint32_t id = store.AddImage(IndexImage(4, 2));
  // u' = 2 u + 0.5, v' = 1 - v (an OBJ map with -s 2 and -o 0.5).
  store.Bind({3,
              TextureSlot::kBaseColor,
              id,
              {TextureWrap::kRepeat, TextureWrap::kRepeat, true},
              {2, 0, 0.5f, 0, -1, 1}});
  EXPECT_TRUE(store.HasBaseColor(3));
  EXPECT_FALSE(store.HasBaseColor(0));
  EXPECT_FALSE(store.HasBaseColor(99));
  EXPECT_EQ(store.BaseColorAt(0, {0.3f, 0.3f}), glm::vec3(1.0f));  // no texture: factor alone
  // uv (0.1, 0.1) -> (0.7, 0.9): texel (2, 1).
  const glm::vec3 c = store.BaseColorAt(3, {0.1f, 0.1f});
  EXPECT_FLOAT_EQ(c.x, 3.0f / 255);
  EXPECT_FLOAT_EQ(c.y, 2.0f / 255);
  layout::Material m{};
  m.diffuse[0] = 0.5f;
  m.diffuse[1] = 0.25f;
  m.diffuse[2] = 1.0f;
  const glm::vec3 a = store.AlbedoAt(m, 3, {0.1f, 0.1f});
  EXPECT_FLOAT_EQ(a.x, 0.5f * 3 / 255);
  EXPECT_FLOAT_EQ(a.y, 0.25f * 2 / 255);
  EXPECT_EQ(store.AlbedoAt(m, 0, {0.1f, 0.1f}), glm::vec3(0.5f, 0.25f, 1.0f));
  EXPECT_EQ(store.bytes(), 4u * 2 * 3);
  // A sample's texture colour: the interpolated coordinates, packed.
  const glm::vec2 uv[3] = {{0, 0}, {0.2f, 0}, {0, 0.2f}};
  float rgb[3];
  DecodeRgb9e5(SampleTextureColor(store, 3, uv, 0.5f, 0.5f), rgb);  // uv (0.1, 0.1)
  EXPECT_NEAR(rgb[0], 3.0f / 255, 3.0f / 255 / 256);
  DecodeRgb9e5(SampleTextureColor(store, 0, uv, 0.5f, 0.5f), rgb);
  EXPECT_EQ(rgb[0], 1.0f);  // untextured: exactly one
}

TEST_F(TextureTest, PngAndJpegDecodeToRgb8) {
  const TextureImage rgba = DecodeTextureFile(kData / "tex_rgba_2x2.png", TextureEncoding::kSrgb);
  EXPECT_EQ(rgba.width, 2u);
  EXPECT_EQ(rgba.height, 2u);
  EXPECT_EQ(rgba.texels,
            (std::vector<std::uint8_t>{255, 0, 0, 0, 255, 0, 0, 0, 255, 255, 255, 255}));  // alpha dropped
  EXPECT_NE(rgba.name.find("tex_rgba_2x2.png"), std::string::npos);
  const TextureImage grey = DecodeTextureFile(kData / "tex_grey16_2x1.png", TextureEncoding::kLinear);
  EXPECT_EQ(grey.texels, (std::vector<std::uint8_t>{0, 0, 0, 255, 255, 255}));  // 16 bits to 8, grey to RGB
  const TextureImage jpeg = DecodeTextureFile(kData / "tex_8x8.jpg", TextureEncoding::kSrgb);
  ASSERT_EQ(jpeg.width, 8u);
  EXPECT_NEAR(jpeg.texels[0], 200, 8);          // left half red
  EXPECT_NEAR(jpeg.texels[3 * 7 + 2], 200, 8);  // right half blue
  EXPECT_NEAR(jpeg.texels[3 * (8 * 5 + 6) + 0], 30, 8);
}

TEST_F(TextureTest, UntrustedImagesFailNamingTheFile) {
  ExpectError([&] { DecodeTextureFile(dir_ / "absent.png", TextureEncoding::kSrgb); }, ExitCode::kBadInput,
              {"absent.png: cannot open"});
  // The header's size is refused before any texel is decoded.
  ExpectError([&] { DecodeTextureFile(kData / "tex_huge_header.png", TextureEncoding::kSrgb); },
              ExitCode::kUnsupported,
              {"tex_huge_header.png: PNG image of 20000x20000 texels", "at most 16384"});
  // A PNG cut short and one with its image data corrupted: bad input, the decoder's reason.
  std::ifstream in(kData / "tex_rgba_2x2.png", std::ios::binary);
  const std::string png((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ExpectError([&] { DecodeTextureFile(Write("cut.png", png.substr(0, 40)), TextureEncoding::kSrgb); },
              ExitCode::kBadInput, {"cut.png: cannot decode the PNG image"});
  std::string corrupt = png;
  for (std::size_t i = 41; i < 60 && i < corrupt.size(); ++i) corrupt[i] = char(0x5A);
  ExpectError([&] { DecodeTextureFile(Write("corrupt.png", corrupt), TextureEncoding::kSrgb); },
              ExitCode::kBadInput, {"corrupt.png: cannot"});
  ExpectError(
      [&] {
        DecodeTextureFile(Write("cut.jpg", std::string("\xFF\xD8\xFF\xE0", 4)), TextureEncoding::kSrgb);
      },
      ExitCode::kBadInput, {"cut.jpg: cannot", "JPEG"});
  // Other formats (GIF, BMP, text) are refused by their signature.
  ExpectError([&] { DecodeTextureFile(Write("a.gif", "GIF89a\x01\x00\x01\x00"), TextureEncoding::kSrgb); },
              ExitCode::kUnsupported, {"a.gif: not a PNG or JPEG image"});
  ExpectError([&] { DecodeTextureFile(Write("empty.png", ""), TextureEncoding::kSrgb); }, ExitCode::kBadInput,
              {"empty.png: empty file"});
}

std::string Base64(const std::string& bytes) {
  static const char* k = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  for (std::size_t i = 0; i < bytes.size(); i += 3) {
    const std::uint32_t n = std::uint32_t(std::uint8_t(bytes[i])) << 16 |
                            (i + 1 < bytes.size() ? std::uint32_t(std::uint8_t(bytes[i + 1])) << 8 : 0) |
                            (i + 2 < bytes.size() ? std::uint32_t(std::uint8_t(bytes[i + 2])) : 0);
    out += k[n >> 18 & 63];
    out += k[n >> 12 & 63];
    out += i + 1 < bytes.size() ? k[n >> 6 & 63] : '=';
    out += i + 2 < bytes.size() ? k[n & 63] : '=';
  }
  return out;
}

// A unit quad in z = 0 with TEXCOORD_0 = its xy, one material whose baseColorTexture is
// `texture_info` (JSON) over image `image_uri`, sampler `sampler` (JSON).
std::string QuadGltf(const std::string& texture_info, const std::string& image_uri,
                     const std::string& sampler) {
  std::string buf;
  auto put = [&](const void* p, std::size_t n) { buf.append(static_cast<const char*>(p), n); };
  const float pos[12] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0};
  const float uv[8] = {0, 0, 1, 0, 1, 1, 0, 1};
  const std::uint16_t idx[6] = {0, 1, 2, 0, 2, 3};
  put(pos, sizeof pos);
  put(uv, sizeof uv);
  put(idx, sizeof idx);
  return R"({"asset": {"version": "2.0"}, "extensionsUsed": ["KHR_texture_transform"],
  "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
  "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "indices": 2, "material": 0}]}],
  "materials": [{"pbrMetallicRoughness": {"metallicFactor": 0, "baseColorFactor": [0.5, 1, 1, 1], "baseColorTexture": )" +
         texture_info + R"(}}],
  "textures": [{"source": 0, "sampler": 0}], "samplers": [)" +
         sampler + R"(], "images": [{"uri": ")" + image_uri + R"("}],
  "buffers": [{"byteLength": 92, "uri": "data:application/octet-stream;base64,)" +
         Base64(buf) + R"("}],
  "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 48}, {"buffer": 0, "byteOffset": 48, "byteLength": 32},
                  {"buffer": 0, "byteOffset": 80, "byteLength": 12}],
  "accessors": [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]},
                {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC2"},
                {"bufferView": 2, "componentType": 5123, "count": 6, "type": "SCALAR"}]})";
}

TEST_F(TextureTest, GltfBaseColorTextureWithItsSamplerAndCoordinates) {
  fs::copy_file(kData / "tex_rgba_2x2.png", dir_ / "t.png");
  const Scene s =
      ImportScene(Write("q.gltf", QuadGltf(R"({"index": 0})", "t.png",
                                           R"({"wrapS": 33071, "wrapT": 33648, "magFilter": 9728})")));
  ASSERT_EQ(s.triangles.size(), 2u);
  const std::uint32_t m = s.triangles[0].material;
  ASSERT_TRUE(s.textures.HasBaseColor(m));
  ASSERT_EQ(s.textures.bindings().size(), 1u);
  const TextureBinding& b = s.textures.bindings()[0];
  EXPECT_EQ(b.sampler.wrap_s, TextureWrap::kClampToEdge);
  EXPECT_EQ(b.sampler.wrap_t, TextureWrap::kMirroredRepeat);
  EXPECT_TRUE(b.sampler.nearest);
  EXPECT_EQ(b.transform, kIdentityUvTransform);
  EXPECT_FLOAT_EQ(s.materials[m].diffuse[0], 0.5f);  // the factor stays the material's colour
  // Corner texture coordinates: triangle 0 is vertices 0, 1, 2.
  EXPECT_EQ(s.triangles[0].uv[1], glm::vec2(1, 0));
  EXPECT_EQ(s.triangles[1].uv[2], glm::vec2(0, 1));
  // (0.25, 0.25) is texel (0, 0), red; sRGB 255 is linear 1.
  EXPECT_EQ(s.textures.BaseColorAt(m, {0.25f, 0.25f}), glm::vec3(1, 0, 0));
  EXPECT_EQ(s.textures.BaseColorAt(m, {0.25f, 0.75f}), glm::vec3(0, 0, 1));
  EXPECT_EQ(s.textures.AlbedoAt(s.materials[m], m, {0.75f, 0.75f}), glm::vec3(0.5f, 1, 1));
  // The same scene with the image embedded as a data URI reads the same texels.
  std::ifstream in(kData / "tex_rgba_2x2.png", std::ios::binary);
  const std::string png((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const Scene e =
      ImportScene(Write("e.gltf", QuadGltf(R"({"index": 0})", "data:image/png;base64," + Base64(png), "{}")));
  ASSERT_EQ(e.textures.image_count(), 1u);
  EXPECT_EQ(e.textures.image(0).texels, s.textures.image(0).texels);
}

// KHR_texture_transform's own example: "the lower left quadrant of the source image, rotated
// clockwise 90°" (offset [0, 1], rotation π/2, scale [0.5, 0.5]). Every point of the quad must
// read the lower-left texel of a 2 × 2 image; the opposite rotation direction would read
// outside the image.
TEST_F(TextureTest, GltfTextureTransformMatchesTheExtensionsExample) {
  fs::copy_file(kData / "tex_rgba_2x2.png", dir_ / "t.png");
  const Scene s = ImportScene(
      Write("q.gltf", QuadGltf(R"({"index": 0, "extensions": {"KHR_texture_transform": {"offset": [0, 1],
                          "rotation": 1.57079632679, "scale": [0.5, 0.5]}}})",
                               "t.png", R"({"wrapS": 33071, "wrapT": 33071, "magFilter": 9728})")));
  const std::uint32_t m = s.triangles[0].material;
  const auto& t = s.textures.bindings()[0].transform;
  const glm::vec2 corners[4][2] = {
      {{0, 0}, {0, 1}}, {{1, 0}, {0, 0.5f}}, {{0, 1}, {0.5f, 1}}, {{1, 1}, {0.5f, 0.5f}}};
  for (const auto& [in, out] : corners) {
    const glm::vec2 got = TransformUv(t, in);
    EXPECT_NEAR(got.x, out.x, 1e-6) << in.x << "," << in.y;
    EXPECT_NEAR(got.y, out.y, 1e-6) << in.x << "," << in.y;
  }
  for (float u : {0.05f, 0.5f, 0.95f})
    for (float v : {0.05f, 0.5f, 0.95f})
      EXPECT_EQ(s.textures.BaseColorAt(m, {u, v}), glm::vec3(0, 0, 1)) << u << "," << v;
  // texCoord in the extension overrides the textureInfo's set: TEXCOORD_1 does not exist, so the
  // primitive has no coordinates for it (a warning) and reads (0, 0).
  ::testing::internal::CaptureStderr();
  const Scene o = ImportScene(Write(
      "o.gltf",
      QuadGltf(R"({"index": 0, "extensions": {"KHR_texture_transform": {"texCoord": 1}}})", "t.png", "{}")));
  const std::string warnings = ::testing::internal::GetCapturedStderr();
  EXPECT_NE(warnings.find("have no TEXCOORD for it"), std::string::npos) << warnings;
  EXPECT_EQ(o.triangles[0].uv[1], glm::vec2(0, 0));
}

// A GLB's images live in its BIN chunk, named by a bufferView (read bounds-checked, not trusted
// to tinygltf's unchecked pointer).
TEST_F(TextureTest, GlbImageInABufferView) {
  std::ifstream in(kData / "tex_rgba_2x2.png", std::ios::binary);
  const std::string png((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::string bin;
  auto put = [&](const void* p, std::size_t n) { bin.append(static_cast<const char*>(p), n); };
  const float pos[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  const float uv[6] = {0.25f, 0.75f, 0.25f, 0.75f, 0.25f, 0.75f};
  put(pos, sizeof pos);
  put(uv, sizeof uv);
  bin += png;
  while (bin.size() % 4) bin += '\0';
  auto glb = [&](std::size_t image_length) {
    std::string json = R"({"asset": {"version": "2.0"}, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
      "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "material": 0}]}],
      "materials": [{"pbrMetallicRoughness": {"metallicFactor": 0, "baseColorTexture": {"index": 0}}}],
      "textures": [{"source": 0}], "images": [{"bufferView": 2, "mimeType": "image/png"}],
      "buffers": [{"byteLength": )" +
                       std::to_string(bin.size()) + R"(}],
      "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36}, {"buffer": 0, "byteOffset": 36, "byteLength": 24},
                      {"buffer": 0, "byteOffset": 60, "byteLength": )" +
                       std::to_string(image_length) + R"(}],
      "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]},
                    {"bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC2"}]})";
    while (json.size() % 4) json += ' ';
    std::string out = "glTF";
    auto u32 = [&](std::uint32_t v) { out.append(reinterpret_cast<const char*>(&v), 4); };
    u32(2);
    u32(std::uint32_t(12 + 8 + json.size() + 8 + bin.size()));
    u32(std::uint32_t(json.size()));
    out += "JSON" + json;
    u32(std::uint32_t(bin.size()));
    out += std::string("BIN\0", 4) + bin;
    return out;
  };
  const Scene s = ImportScene(Write("t.glb", glb(png.size())));
  ASSERT_EQ(s.textures.image_count(), 1u);
  EXPECT_EQ(s.textures.BaseColorAt(s.triangles[0].material, {0.25f, 0.75f}), glm::vec3(0, 0, 1));
  try {
    ImportScene(Write("u.glb", glb(bin.size())));  // the image's view runs past the buffer
    ADD_FAILURE() << "an image view past its buffer was accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadInput) << e.what();
    EXPECT_NE(std::string(e.what()).find("u.glb: bufferView 2: bytes 60 + "), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("run past the end of buffer 0"), std::string::npos) << e.what();
  }
  // The same buffer as a .gltf's external .bin (read from the file, like the GLB's chunk).
  Write("t.bin", bin);
  std::string gltf = glb(png.size());
  gltf = gltf.substr(20, gltf.find("BIN") - 24);  // the JSON chunk
  const std::string bare = R"("buffers": [{"byteLength": )" + std::to_string(bin.size()) + "}]";
  ASSERT_NE(gltf.find(bare), std::string::npos);
  gltf.replace(gltf.find(bare), bare.size(),
               R"("buffers": [{"byteLength": )" + std::to_string(bin.size()) + R"(, "uri": "t.bin"}])");
  const Scene g = ImportScene(Write("t.gltf", gltf));
  ASSERT_EQ(g.textures.image_count(), 1u);
  EXPECT_EQ(g.textures.BaseColorAt(g.triangles[0].material, {0.25f, 0.75f}), glm::vec3(0, 0, 1));
}

TEST_F(TextureTest, GltfImageThatIsMissingOrBrokenFailsNamingIt) {
  ExpectError([&] { ImportScene(Write("m.gltf", QuadGltf(R"({"index": 0})", "gone.png", "{}"))); },
              ExitCode::kBadInput, {"m.gltf: image 0: ", "gone.png: cannot open"});
  Write("bad.png", "\x89PNG\r\n\x1a\n garbage");
  ExpectError([&] { ImportScene(Write("b.gltf", QuadGltf(R"({"index": 0})", "bad.png", "{}"))); },
              ExitCode::kBadInput, {"bad.png (", "b.gltf: image 0)", "cannot read the PNG header"});
  ExpectError(
      [&] { ImportScene(Write("d.gltf", QuadGltf(R"({"index": 0})", "data:image/png;base64,AAAA", "{}"))); },
      ExitCode::kUnsupported, {"d.gltf: image 0 (embedded): not a PNG or JPEG"});
  ExpectError(
      [&] { ImportScene(Write("s.gltf", QuadGltf(R"({"index": 0})", "gone.png", R"({"wrapS": 7})"))); },
      ExitCode::kBadInput, {"sampler 0: wrapS 7 is not a wrap mode"});
}

TEST_F(TextureTest, ObjMapKdWithOffsetAndScale) {
  fs::copy_file(kData / "tex_rgba_2x2.png", dir_ / "t.png");
  Write("m.mtl",
        "newmtl tex\nKd 0.5 0.5 0.5\nmap_Kd -blendu on -o 0.5 0 -s 0.5 0.5 1 -clamp off t.png\nnewmtl "
        "plain\nKd 1 1 1\n");
  const Scene s = ImportScene(Write("q.obj",
                                    "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nvt 0 0\nvt 1 0\nvt 1 1\n"
                                    "usemtl tex\nf 1/1 2/2 3/3\nusemtl plain\nf 1/1 2/2 3/3\n"));
  ASSERT_EQ(s.triangles.size(), 2u);
  const std::uint32_t m = s.triangles[0].material;
  ASSERT_TRUE(s.textures.HasBaseColor(m));
  EXPECT_FALSE(s.textures.HasBaseColor(s.triangles[1].material));
  EXPECT_EQ(s.triangles[0].uv[2], glm::vec2(1, 1));
  EXPECT_EQ(s.triangles[1].uv[2], glm::vec2(0, 0));                // untextured material: no coordinates kept
  const std::array<float, 6> want = {0.5f, 0, 0.5f, 0, -0.5f, 1};  // u' = 0.5u + 0.5, v' = 1 - 0.5v
  EXPECT_EQ(s.textures.bindings()[0].transform, want);
  // vt (0.5, 0.5) -> image (0.75, 0.75), the centre of texel (1, 1): white. vt (-0.5, 1.5) ->
  // (0.25, 0.25), texel (0, 0): red. Without the flip of v or the offset both would differ.
  EXPECT_EQ(s.textures.BaseColorAt(m, {0.5f, 0.5f}), glm::vec3(1, 1, 1));
  EXPECT_EQ(s.textures.BaseColorAt(m, {-0.5f, 1.5f}), glm::vec3(1, 0, 0));
}

TEST_F(TextureTest, ObjMapKdThatIsMissingFailsNamingTheMtlLine) {
  Write("m.mtl", "newmtl tex\n\nmap_Kd nothere.png\n");
  ExpectError(
      [&] { ImportScene(Write("q.obj", "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nusemtl tex\nf 1 2 3\n")); },
      ExitCode::kBadInput, {"m.mtl:3: map_Kd: ", "nothere.png: cannot open"});
  Write("n.mtl", "newmtl tex\nmap_Kd -o\n");
  ExpectError([&] { ImportScene(Write("n.obj", "mtllib n.mtl\nv 0 0 0\nusemtl tex\n")); },
              ExitCode::kBadInput, {"n.mtl:2: map_Kd -o needs 1 to 3 numbers"});
  // A texture no face uses is never decoded.
  Write("u.mtl", "newmtl tex\nmap_Kd nothere.png\n");
  EXPECT_NO_THROW(ImportScene(Write("u.obj", "mtllib u.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3\n")));
}

// PLY meshes carry their texture coordinates (u, v or s, t) on every triangle, for a texture a
// scene description binds to them (a Mitsuba bitmap).
TEST_F(TextureTest, PlyTextureCoordinatesAreKept) {
  const std::string head =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
      "property float z\nproperty float ";
  const std::string body =
      "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
      "0 0 0 0.25 0.5\n1 0 0 1 0.5\n0 1 0 0.25 1\n3 0 1 2\n";
  for (const char* names :
       {"u\nproperty float v\n", "s\nproperty float t\n", "texture_u\nproperty float texture_v\n"}) {
    const Scene s = ImportScene(Write("m.ply", head + names + body));
    ASSERT_EQ(s.triangles.size(), 1u) << names;
    EXPECT_EQ(s.triangles[0].uv[0], glm::vec2(0.25f, 0.5f)) << names;
    EXPECT_EQ(s.triangles[0].uv[2], glm::vec2(0.25f, 1.0f)) << names;
  }
  const Scene n = ImportScene(Write("n.ply", head + "q\nproperty float r\n" + body));
  EXPECT_EQ(n.triangles[0].uv[1], glm::vec2(0, 0));
}

TEST_F(TextureTest, TextureChunksReadBackIntoTheSameLookups) {
  fs::copy_file(kData / "tex_rgba_2x2.png", dir_ / "t.png");
  fs::copy_file(kData / "tex_8x8.jpg", dir_ / "j.jpg");
  TextureStore store;
  store.BindBaseColorFile(1, dir_ / "t.png", {TextureWrap::kMirroredRepeat, TextureWrap::kClampToEdge, false},
                          {0.5f, 0.25f, 0.1f, -0.25f, 0.5f, 0.9f});
  store.BindBaseColorFile(2, dir_ / "j.jpg");
  store.BindBaseColorFile(4, dir_ / "t.png");  // the same file again: one image
  EXPECT_EQ(store.image_count(), 2u);
  {
    ArchiveWriter w = ArchiveWriter::Create(dir_ / "a.ooc");
    WriteTextureChunks(store, w);
    w.Finish();
  }
  const ArchiveReader r = ArchiveReader::Open(dir_ / "a.ooc");
  EXPECT_EQ(r.FindAll(ChunkKind::kTexture).size(), 2u);
  const TextureStore back = ReadTextureStore(r, 5);
  ASSERT_EQ(back.bindings().size(), 3u);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-2.0f, 3.0f);
  for (int i = 0; i < 2000; ++i) {
    const glm::vec2 uv(u(rng), u(rng));
    for (std::uint32_t m = 0; m < 5; ++m) ASSERT_EQ(back.BaseColorAt(m, uv), store.BaseColorAt(m, uv)) << m;
  }
  // The archive's materials bound the table: a store for fewer materials is refused.
  ExpectError([&] { ReadTextureStore(r, 3); }, ExitCode::kBadInput, {"material textures", "material 4 of 3"});
  // An archive without texture chunks (every archive before 1.3) gives an empty store.
  {
    ArchiveWriter w = ArchiveWriter::Create(dir_ / "b.ooc");
    w.Finish();
  }
  EXPECT_TRUE(ReadTextureStore(ArchiveReader::Open(dir_ / "b.ooc"), 3).empty());
}

// The decoded textures stay in memory for the whole build, so the sorts and caches get what
// they leave of --host-budget, and textures beyond 3/4 of it are said to overrun it.
TEST_F(TextureTest, DecodedTexturesCountAgainstTheHostBudget) {
  fs::copy_file(kData / "tex_1024_grey.png", dir_ / "t.png");  // 3 MiB decoded
  Write("m.mtl", "newmtl t\nmap_Kd t.png\nnewmtl lamp\nKe 5 5 5\n");
  const fs::path obj =
      Write("s.obj",
            "mtllib m.mtl\nv -1 0 -1\nv 1 0 -1\nv 1 0 1\nv -1 0 1\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
            "v -0.2 1 -0.2\nv 0.2 1 -0.2\nv 0.2 1 0.2\nusemtl t\nf 1/1 4/4 3/3 2/2\nusemtl lamp\nf 5 6 7\n");
  BuildOptions o;
  o.input = obj;
  o.camera.eye = glm::vec3(0, 2, 3);
  o.camera.target = glm::vec3(0, 0, 0);
  o.camera.up = glm::vec3(0, 1, 0);
  o.width = o.height = 8;
  o.vpls = 200;
  for (const std::uint64_t budget : {std::uint64_t(64) << 20, std::uint64_t(2) << 20}) {
    o.host_budget = budget;
    o.output = dir_ / ("b" + std::to_string(budget) + ".ooc");
    ::testing::internal::CaptureStderr();
    const nlohmann::json summary = Build(o);
    const std::string log = ::testing::internal::GetCapturedStderr();
    EXPECT_EQ(summary["textures"]["decoded_bytes"], 3u << 20);
    // Held once: the view stage shares the imported images instead of decoding the archive's
    // texture chunks into a second copy (which would hold 6 MiB).
    EXPECT_EQ(summary["textures"]["held_bytes"], 3u << 20);
    EXPECT_EQ(summary["textures"]["images"], 1);
    if (budget == (std::uint64_t(64) << 20)) {
      EXPECT_EQ(summary["textures"]["sort_budget_bytes"], budget - (3u << 20));
      EXPECT_EQ(log.find("raise --host-budget"), std::string::npos) << log;
    } else {
      // 3 MiB of texels in a 2 MiB budget: the sorts keep a quarter, and the log says by how much
      // the build exceeds the budget.
      EXPECT_EQ(summary["textures"]["sort_budget_bytes"], budget / 4);
      EXPECT_NE(log.find("decode to 3.00 MiB"), std::string::npos) << log;
      EXPECT_NE(log.find("needs about 3.50 MiB; raise --host-budget"), std::string::npos) << log;
    }
    // `ooc-prep view` holds the archive's textures for all its frames: its light chunk cache gets
    // a quarter of what they leave of --host-budget, as the build's does.
    ViewOptions v;
    v.archive = o.output;
    v.view = "side";
    v.camera.eye = glm::vec3(1, 2, 3);
    v.host_budget = budget;
    ::testing::internal::CaptureStderr();
    const nlohmann::json added = AddViews(v);
    const std::string view_log = ::testing::internal::GetCapturedStderr();
    EXPECT_EQ(added["textures"]["decoded_bytes"], 3u << 20);
    const std::uint64_t left = budget == (std::uint64_t(64) << 20) ? budget - (3u << 20) : budget / 4;
    EXPECT_EQ(added["textures"]["light_cache_budget_bytes"], left / 4);
    EXPECT_EQ(added["views"][0]["lights"]["cache"]["budget_bytes"], left / 4);
    EXPECT_EQ(view_log.find("raise --host-budget") != std::string::npos, budget == (std::uint64_t(2) << 20))
        << view_log;
  }
}

// --adaptive-spp refines the pixels a texture edge crosses: a quad filling the view, with a 4 x 4
// checker on it, refines no pixel untextured (one plane, one material) and the pixels on the
// checker's edges textured; each sample carries the colour of its own point. In one pass (every
// pixel's rays decide), only the pixels a line crosses; in two (the centre hits decide), those and
// the neighbours across the line.
TEST(TexturedSamples, AdaptiveSamplingRefinesTextureEdges) {
  std::vector<std::array<float, 4>> one_pass_kept;
  for (const bool two_pass : {false, true}) {
    SCOPED_TRACE(two_pass ? "two passes" : "one pass");
    Scene scene;
    layout::Material m{};
    m.diffuse[0] = m.diffuse[1] = m.diffuse[2] = 1;
    scene.materials = {m};
    scene.material_names = {"quad"};
    for (const auto& [a, b, c] :
         {std::array<glm::vec2, 3>{glm::vec2(0, 0), glm::vec2(1, 0), glm::vec2(1, 1)},
          std::array<glm::vec2, 3>{glm::vec2(0, 0), glm::vec2(1, 1), glm::vec2(0, 1)}}) {
      SceneTriangle t;
      const glm::vec2 uv[3] = {a, b, c};
      for (int k = 0; k < 3; ++k) {
        t.p[k] = glm::vec3(4 * uv[k].x - 2, 2 - 4 * uv[k].y, 0);  // image v down, world y up
        t.uv[k] = uv[k];
      }
      scene.triangles.push_back(t);
    }
    Camera cam;
    cam.eye = {0, 0, 2};
    cam.target = {0, 0, 0};
    cam.fov_deg = 60;  // sees [-1.15, 1.15]²: inside the quad
    auto trace = [&](PrimaryStats* st, std::vector<std::uint32_t>* colours) {
      PixelSampling sampling{4, true, 1};
      sampling.refine_from_centres = two_pass;
      PrimaryVisibility pv(cam, 32, 32, sampling);
      EmbreeDevice device;
      std::vector<layout::Triangle> tris = {MakeSortRecord(scene, 0), MakeSortRecord(scene, 1)};
      const GeometryChunk chunk = ConstructSbvh(device.get(), tris);
      // The texture coordinates reach the samples through the chunk's shading records.
      ShadingChunk shading = MakeShadingChunk(chunk.triangles.size());
      for (const layout::Triangle& t : chunk.triangles)
        AppendTriangleShading(scene.triangles[t.prim_id], shading);
      pv.TraceChunk(chunk, shading);
      if (pv.AddRefinementRays(scene.textures) > 0) pv.TraceChunk(chunk, shading);
      return pv.Samples(scene.materials, scene.textures, st, colours);
    };
    PrimaryStats plain;
    std::vector<std::uint32_t> none;
    trace(&plain, &none);
    EXPECT_EQ(plain.refined_pixels, 0u);
    EXPECT_TRUE(none.empty());  // no textured sample: no array
    TextureImage checker;
    checker.width = checker.height = 4;
    checker.encoding = TextureEncoding::kSrgb;
    for (int y = 0; y < 4; ++y)
      for (int x = 0; x < 4; ++x)
        for (int k = 0; k < 3; ++k) checker.texels.push_back((x + y) % 2 ? 255 : 0);
    scene.textures.Bind({0,
                         TextureSlot::kBaseColor,
                         scene.textures.AddImage(checker),
                         {TextureWrap::kRepeat, TextureWrap::kRepeat, true},
                         kIdentityUvTransform});
    PrimaryStats st;
    std::vector<std::uint32_t> colours;
    const std::vector<layout::SurfaceSample> samples = trace(&st, &colours);
    // The view spans uv [0.21, 0.79]: the checker lines at u, v = 0.25 and 0.75 cross pixel
    // columns and rows 2 and 29, 0.16 of a pixel in, where the centre ray and a jittered one fall
    // on both sides of the line about half of the time (u, v = 0.5 lies on a pixel border): about
    // 4 × 32 × 0.54 = 69 pixels refine, and only pixels a line crosses. In two passes the centres
    // of columns (rows) 1 and 2, 15 and 16, 29 and 30 lie on either side of a line: those
    // 6 × 32 × 2 - 36 = 348 pixels are candidates, and their own rays refine the same pixels as
    // one pass, with the same samples.
    EXPECT_GE(st.refined_pixels, 40u);
    EXPECT_LE(st.refined_pixels, 4u * 32);
    EXPECT_EQ(st.refine_candidates, two_pass ? 348u : 0u);
    std::vector<std::array<float, 4>> kept;  // each sample's pixel, weight and position
    for (const auto& smp : samples)
      kept.push_back({float(smp.pixel), smp.weight, smp.position[0], smp.position[1]});
    if (two_pass)
      EXPECT_EQ(kept, one_pass_kept);
    else
      one_pass_kept = kept;
    EXPECT_EQ(samples.size(), 32u * 32 + 3 * st.refined_pixels);
    for (const layout::SurfaceSample& smp : samples) {
      if (smp.weight == 1.0f) continue;  // a uniform pixel's centre sample
      const int px = int(smp.pixel % 32), py = int(smp.pixel / 32);
      auto on_line = [&](int c) { return c == 2 || c == 29 || c == 15 || c == 16; };
      EXPECT_TRUE(on_line(px) || on_line(py)) << px << "," << py;
    }
    ASSERT_EQ(colours.size(), samples.size());
    EXPECT_EQ(st.textured_samples, samples.size());
    for (std::size_t i = 0; i < samples.size(); ++i) {
      const glm::vec2 uv((samples[i].position[0] + 2) / 4, (2 - samples[i].position[1]) / 4);
      const glm::vec3 want = scene.textures.BaseColorAt(0, uv);
      float got[3];
      DecodeRgb9e5(colours[i], got);
      ASSERT_EQ(got[0], want.x) << i;  // black or white: exact in RGB9E5
    }
  }
}

TEST(SampleTreeCompanion, TextureColoursFollowTheirSamples) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::vector<layout::SurfaceSample> samples(5000);
  for (std::uint32_t i = 0; i < samples.size(); ++i) {
    auto& s = samples[i];
    for (int k = 0; k < 3; ++k) s.position[k] = std::round(u(rng) * 8) / 8;  // many ties
    s.normal[2] = 1;
    s.pixel = i / 3;
    s.weight = float(i);  // names the sample
  }
  std::vector<layout::SurfaceSample> plain = samples, paired = samples;
  std::vector<std::uint32_t> companion(samples.size());
  for (std::uint32_t i = 0; i < companion.size(); ++i) companion[i] = i;
  const SampleTree a = ClusterSurfaceSamples(plain);
  const SampleTree b = ClusterSurfaceSamples(paired, kDefaultMaxLeafSamples, &companion);
  ASSERT_EQ(std::memcmp(plain.data(), paired.data(), plain.size() * sizeof(layout::SurfaceSample)), 0)
      << "the companion changed the order";
  ASSERT_EQ(a.nodes.size(), b.nodes.size());
  for (std::size_t n = 0; n < a.nodes.size(); ++n) {
    EXPECT_EQ(a.nodes[n].first, b.nodes[n].first);
    EXPECT_EQ(a.nodes[n].count, b.nodes[n].count);
  }
  for (std::uint32_t i = 0; i < paired.size(); ++i) ASSERT_EQ(float(companion[i]), paired[i].weight) << i;
}

// The light paths' bounces read the textures: a floor black on its left half (x < 0) and white
// on its right keeps every bounce VPL on the right (a path ends at a black albedo), and those
// carry the white albedo, not the factor times grey.
TEST(TexturedVpls, BouncesTakeTheTextureAtTheHit) {
  Scene scene;
  layout::Material floor{}, light{};
  for (int k = 0; k < 3; ++k) {
    floor.diffuse[k] = 1.0f;
    light.emission[k] = 10.0f;
  }
  light.flags = layout::kMaterialEmissive;
  scene.materials = {floor, light};
  scene.material_names = {"floor", "light"};
  auto add = [&](glm::vec3 a, glm::vec3 b, glm::vec3 c, std::uint32_t m, glm::vec2 ua, glm::vec2 ub,
                 glm::vec2 uc) {
    SceneTriangle t;
    t.p[0] = a, t.p[1] = b, t.p[2] = c;
    t.uv[0] = ua, t.uv[1] = ub, t.uv[2] = uc;
    t.material = m;
    scene.triangles.push_back(t);
  };
  // uv = ((x + 1) / 2, (z + 1) / 2) on the floor y = 0, x, z in [-1, 1].
  add({-1, 0, -1}, {-1, 0, 1}, {1, 0, 1}, 0, {0, 0}, {0, 1}, {1, 1});
  add({-1, 0, -1}, {1, 0, 1}, {1, 0, -1}, 0, {0, 0}, {1, 1}, {1, 0});
  add({-0.2f, 1, -0.2f}, {0.2f, 1, -0.2f}, {0.2f, 1, 0.2f}, 1, {}, {}, {});  // faces down
  add({-0.2f, 1, -0.2f}, {0.2f, 1, 0.2f}, {-0.2f, 1, 0.2f}, 1, {}, {}, {});
  VplGenerationParams p;
  p.vpl_count = 8000;
  p.bounces = 1;
  auto run = [&](std::uint64_t* left, std::uint64_t* right) {
    return GenerateVpls(scene, p, [&](const Vpl& v, std::uint32_t bounce) {
      if (bounce == 1) (v.position[0] < 0 ? *left : *right) += 1;
    });
  };
  std::uint64_t plain_left = 0, plain_right = 0;
  const VplStats plain = run(&plain_left, &plain_right);  // untextured: a white floor
  TextureImage half;
  half.width = 2;
  half.height = 1;
  half.encoding = TextureEncoding::kSrgb;
  half.texels = {0, 0, 0, 255, 255, 255};
  scene.textures.Bind({0,
                       TextureSlot::kBaseColor,
                       scene.textures.AddImage(half),
                       {TextureWrap::kClampToEdge, TextureWrap::kClampToEdge, true},
                       kIdentityUvTransform});
  std::uint64_t left = 0, right = 0;
  const VplStats textured = run(&left, &right);
  EXPECT_GT(plain_left, 500u);
  EXPECT_EQ(left, 0u);
  EXPECT_GT(right, 500u);
  // The right half is white: half the untextured floor's bounce power (the scene is symmetric).
  const double ratio = textured.power_per_bounce[1][0] / plain.power_per_bounce[1][0];
  EXPECT_NEAR(ratio, 0.5, 0.05);
  EXPECT_NEAR(textured.power_per_bounce[0][0], plain.power_per_bounce[0][0],
              1e-3 * plain.power_per_bounce[0][0]);
}

}  // namespace
}  // namespace ooc::prep
