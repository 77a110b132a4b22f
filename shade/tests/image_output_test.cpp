// EXR round trips (float and half RGB, extra layers) and the PNG preview's header and pixels.
#include "ooc/shade/output/image_output.h"

#include <gtest/gtest.h>
#include <png.h>
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "ooc/format/error.h"

namespace ooc::shade {
namespace {

std::string TempPath(const std::string& name) {
  return (std::filesystem::temp_directory_path() /
          ("ooc_image_test_" + std::to_string(::getpid()) + "_" + name))
      .string();
}

std::vector<float> Pattern(int w, int h) {
  std::vector<float> rgb(3 * std::size_t(w) * std::size_t(h));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c)
        rgb[3 * (std::size_t(y) * w + x) + c] = 0.01f * float(x) + 0.37f * float(y) + 1.5f * float(c) - 0.2f;
  return rgb;
}

TEST(ExrTest, FloatRoundTripWithExtraLayers) {
  const int w = 17, h = 9;
  const auto rgb = Pattern(w, h);
  std::vector<float> cut(std::size_t(w) * h), direct_r(cut.size());
  for (std::size_t i = 0; i < cut.size(); ++i) {
    cut[i] = float(i % 13);
    direct_r[i] = 0.25f * float(i);
  }
  const std::string path = TempPath("float.exr");
  const ExrChannel extra[] = {{"cut_size", cut}, {"direct.R", direct_r}};
  WriteExr(path, w, h, rgb, extra);
  ExrImage img = ReadExr(path);
  EXPECT_EQ(img.width, w);
  EXPECT_EQ(img.height, h);
  EXPECT_EQ(img.rgb, rgb) << "FLOAT channels round-trip bit-exactly";
  EXPECT_EQ(ReadExrChannel(path, "cut_size"), cut);
  EXPECT_EQ(ReadExrChannel(path, "direct.R"), direct_r);
  EXPECT_EQ(img.channel_names.size(), 5u);
  // No temporary file is left beside the output.
  for (const auto& e : std::filesystem::directory_iterator(std::filesystem::path(path).parent_path()))
    EXPECT_EQ(e.path().string().find(path + ".tmp"), std::string::npos);
  try {
    ReadExrChannel(path, "albedo.G");
    FAIL() << "missing channel";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadInput);
  }
  std::filesystem::remove(path);
}

TEST(ExrTest, HalfRoundTripWithinHalfPrecision) {
  const int w = 8, h = 5;
  const auto rgb = Pattern(w, h);
  const std::string path = TempPath("half.exr");
  WriteExr(path, w, h, rgb, {}, ExrPixelType::kHalf);
  ExrImage img = ReadExr(path);
  ASSERT_EQ(img.rgb.size(), rgb.size());
  for (std::size_t i = 0; i < rgb.size(); ++i)
    EXPECT_NEAR(img.rgb[i], rgb[i], std::abs(rgb[i]) * 1e-3 + 1e-4);
  std::filesystem::remove(path);
}

TEST(ExrTest, WriteAndReadFailuresHaveTheirExitCodes) {
  const std::vector<float> rgb(3 * 4, 0.5f);
  try {
    WriteExr("/nonexistent-dir/x/out.exr", 2, 2, rgb);
    FAIL() << "unwritable path";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kWriteFailure);
    EXPECT_NE(std::string(e.what()).find("/nonexistent-dir/x/out.exr"), std::string::npos);
  }
  const std::string garbage = TempPath("garbage.exr");
  std::ofstream(garbage) << "this is not an OpenEXR file";
  try {
    ReadExr(garbage);
    FAIL() << "not an EXR";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadInput);
  }
  std::filesystem::remove(garbage);
}

TEST(PngTest, SrgbEncoding) {
  EXPECT_EQ(EncodeSrgb8(0.0f), 0);
  EXPECT_EQ(EncodeSrgb8(1.0f), 255);
  EXPECT_EQ(EncodeSrgb8(7.5f), 255) << "clipped";
  EXPECT_EQ(EncodeSrgb8(-1.0f), 0);
  EXPECT_EQ(EncodeSrgb8(std::nanf("")), 0);
  EXPECT_EQ(EncodeSrgb8(0.5f), 188);   // 1.055 * 0.5^(1/2.4) - 0.055 = 0.7354
  EXPECT_EQ(EncodeSrgb8(0.002f), 7);   // linear segment: 12.92 * 0.002 * 255 = 6.6
  EXPECT_EQ(EncodeSrgb8(0.18f), 118);  // middle grey
}

TEST(PngTest, WritesRgb8WithTheRightHeaderAndPixels) {
  const int w = 13, h = 7;
  std::vector<float> rgb(3 * w * h);
  for (int i = 0; i < w * h; ++i) {
    rgb[3 * i + 0] = float(i) / float(w * h);
    rgb[3 * i + 1] = 0.5f;
    rgb[3 * i + 2] = i % 2 ? 2.0f : -0.5f;
  }
  const std::string path = TempPath("preview.png");
  WritePng(path, w, h, rgb);
  std::ifstream in(path, std::ios::binary);
  std::vector<unsigned char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_GE(bytes.size(), 33u);
  const unsigned char signature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  for (int i = 0; i < 8; ++i) EXPECT_EQ(bytes[i], signature[i]);
  EXPECT_EQ(std::string(bytes.begin() + 12, bytes.begin() + 16), "IHDR");
  auto be32 = [&](std::size_t at) {
    return std::uint32_t(bytes[at]) << 24 | std::uint32_t(bytes[at + 1]) << 16 |
           std::uint32_t(bytes[at + 2]) << 8 | bytes[at + 3];
  };
  EXPECT_EQ(be32(16), std::uint32_t(w));
  EXPECT_EQ(be32(20), std::uint32_t(h));
  EXPECT_EQ(bytes[24], 8) << "bit depth";
  EXPECT_EQ(bytes[25], 2) << "colour type RGB";

  // Decode and compare with the tonemap.
  png_image image{};
  image.version = PNG_IMAGE_VERSION;
  ASSERT_TRUE(png_image_begin_read_from_file(&image, path.c_str()));
  image.format = PNG_FORMAT_RGB;
  std::vector<unsigned char> pixels(PNG_IMAGE_SIZE(image));
  ASSERT_TRUE(png_image_finish_read(&image, nullptr, pixels.data(), 0, nullptr));
  ASSERT_EQ(pixels.size(), rgb.size());
  for (std::size_t i = 0; i < rgb.size(); ++i) ASSERT_EQ(pixels[i], EncodeSrgb8(rgb[i])) << i;
  std::filesystem::remove(path);
}

TEST(PngTest, UnwritablePathIsAWriteFailure) {
  const std::vector<float> rgb(3, 0.5f);
  try {
    WritePng("/nonexistent-dir/p.png", 1, 1, rgb);
    FAIL() << "unwritable path";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kWriteFailure);
  }
}

}  // namespace
}  // namespace ooc::shade
