// EXR and PNG outputs of ooc-shade render (see image_output.h).
#include "ooc/shade/output/image_output.h"

#include <Imath/half.h>
#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfInputFile.h>
#include <OpenEXR/ImfOutputFile.h>
#include <OpenEXR/ImfStringAttribute.h>
#include <png.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <set>
#include <system_error>

#include "ooc/format/error.h"
#include "ooc/format/open_beneath.h"

namespace ooc::shade {
namespace {

// A temporary name in the same directory (rename is atomic only within one file system).
std::string TempName(const std::string& path) { return path + ".tmp." + std::to_string(::getpid()); }

void CommitTemp(const std::string& temp, const std::string& path) {
  std::error_code ec;
  std::filesystem::rename(temp, path, ec);
  if (ec) {
    std::filesystem::remove(temp, ec);
    ThrowWriteFailure("cannot rename '" + temp + "' to '" + path + "': " + ec.message());
  }
}

void RemoveQuietly(const std::string& temp) {
  std::error_code ec;
  std::filesystem::remove(temp, ec);
}

// Images bigger than this many pixels are refused when reading (a hostile header must not make
// us allocate gigabytes).
constexpr std::int64_t kMaxReadPixels = std::int64_t{1} << 28;
// ReadExrChannels reads every channel: a few more than ooc writes (R, G, B and 11 AOV channels).
constexpr std::size_t kMaxReadChannels = 16;

}  // namespace

void WriteExr(const std::string& path, int width, int height, std::span<const float> rgb,
              std::span<const ExrChannel> extra, ExrPixelType rgb_type,
              std::span<const ExrAttribute> attributes) {
  OOC_CHECK(width > 0 && height > 0);
  const std::size_t pixels = std::size_t(width) * std::size_t(height);
  OOC_CHECK(rgb.size() == 3 * pixels);
  std::set<std::string> names = {"R", "G", "B"};
  for (const auto& c : extra) {
    OOC_CHECK(c.values.size() == pixels);
    OOC_CHECK(!c.name.empty() && names.insert(c.name).second);
  }
  CheckRegularOutput(path, "image");
  const std::string temp = TempName(path);
  try {
    Imf::Header header(width, height);
    header.compression() = Imf::ZIP_COMPRESSION;
    const Imf::PixelType rgb_pixel = rgb_type == ExrPixelType::kHalf ? Imf::HALF : Imf::FLOAT;
    for (const char* c : {"R", "G", "B"}) header.channels().insert(c, Imf::Channel(rgb_pixel));
    for (const auto& c : extra) header.channels().insert(c.name, Imf::Channel(Imf::FLOAT));
    for (const auto& a : attributes) header.insert(a.name, Imf::StringAttribute(a.value));

    Imf::FrameBuffer frame;
    std::vector<half> halves;
    const Imath::Box2i window = header.dataWindow();
    if (rgb_type == ExrPixelType::kHalf) {
      halves.resize(rgb.size());
      for (std::size_t i = 0; i < rgb.size(); ++i) halves[i] = half(rgb[i]);
      for (int k = 0; k < 3; ++k)
        frame.insert(k == 0   ? "R"
                     : k == 1 ? "G"
                              : "B",
                     Imf::Slice::Make(Imf::HALF, halves.data() + k, window, 3 * sizeof(half)));
    } else {
      for (int k = 0; k < 3; ++k)
        frame.insert(k == 0   ? "R"
                     : k == 1 ? "G"
                              : "B",
                     Imf::Slice::Make(Imf::FLOAT, rgb.data() + k, window, 3 * sizeof(float)));
    }
    for (const auto& c : extra)
      frame.insert(c.name, Imf::Slice::Make(Imf::FLOAT, c.values.data(), window, sizeof(float)));
    {
      Imf::OutputFile file(temp.c_str(), header);
      file.setFrameBuffer(frame);
      file.writePixels(height);
    }  // closing the file flushes it before the rename
  } catch (const std::exception& e) {
    RemoveQuietly(temp);
    ThrowWriteFailure("cannot write EXR '" + path + "': " + e.what());
  }
  CommitTemp(temp, path);
}

namespace {
struct OpenedExr {
  Imf::InputFile file;
  Imath::Box2i window;
  int width, height;
  explicit OpenedExr(const std::string& path) : file(path.c_str()) {
    window = file.header().dataWindow();
    const std::int64_t w = std::int64_t(window.max.x) - window.min.x + 1;
    const std::int64_t h = std::int64_t(window.max.y) - window.min.y + 1;
    if (w <= 0 || h <= 0 || w * h > kMaxReadPixels)
      throw std::runtime_error("data window of " + std::to_string(w) + "x" + std::to_string(h) + " pixels");
    width = int(w);
    height = int(h);
  }
};
}  // namespace

ExrImage ReadExr(const std::string& path) {
  ExrImage image;
  try {
    OpenedExr exr(path);
    image.width = exr.width;
    image.height = exr.height;
    image.rgb.assign(3 * std::size_t(exr.width) * std::size_t(exr.height), 0.0f);
    for (auto it = exr.file.header().channels().begin(); it != exr.file.header().channels().end(); ++it)
      image.channel_names.push_back(it.name());
    Imf::FrameBuffer frame;
    for (int k = 0; k < 3; ++k)
      frame.insert(k == 0   ? "R"
                   : k == 1 ? "G"
                            : "B",
                   Imf::Slice::Make(Imf::FLOAT, image.rgb.data() + k, exr.window, 3 * sizeof(float)));
    exr.file.setFrameBuffer(frame);
    exr.file.readPixels(exr.window.min.y, exr.window.max.y);
  } catch (const std::exception& e) {
    ThrowBadInput("cannot read EXR '" + path + "': " + e.what());
  }
  return image;
}

std::vector<float> ReadExrChannel(const std::string& path, const std::string& name) {
  std::vector<float> values;
  try {
    OpenedExr exr(path);
    if (!exr.file.header().channels().findChannel(name))
      throw std::runtime_error("no channel '" + name + "'");
    values.assign(std::size_t(exr.width) * std::size_t(exr.height), 0.0f);
    Imf::FrameBuffer frame;
    frame.insert(name, Imf::Slice::Make(Imf::FLOAT, values.data(), exr.window, sizeof(float)));
    exr.file.setFrameBuffer(frame);
    exr.file.readPixels(exr.window.min.y, exr.window.max.y);
  } catch (const std::exception& e) {
    ThrowBadInput("cannot read EXR '" + path + "': " + e.what());
  }
  return values;
}

ExrChannels ReadExrChannels(const std::string& path) {
  ExrChannels out;
  try {
    OpenedExr exr(path);
    out.width = exr.width;
    out.height = exr.height;
    const Imf::Header& header = exr.file.header();
    for (auto it = header.begin(); it != header.end(); ++it)
      if (const auto* a = dynamic_cast<const Imf::StringAttribute*>(&it.attribute()))
        out.attributes.push_back({it.name(), a->value()});
    const std::size_t pixels = std::size_t(exr.width) * std::size_t(exr.height);
    for (auto it = header.channels().begin(); it != header.channels().end(); ++it)
      out.names.push_back(it.name());
    if (out.names.size() > kMaxReadChannels)
      throw std::runtime_error(std::to_string(out.names.size()) + " channels, more than the " +
                               std::to_string(kMaxReadChannels) + " read");
    out.planes.assign(out.names.size(), std::vector<float>(pixels, 0.0f));
    Imf::FrameBuffer frame;
    for (std::size_t c = 0; c < out.names.size(); ++c)
      frame.insert(out.names[c],
                   Imf::Slice::Make(Imf::FLOAT, out.planes[c].data(), exr.window, sizeof(float)));
    exr.file.setFrameBuffer(frame);
    exr.file.readPixels(exr.window.min.y, exr.window.max.y);
  } catch (const std::exception& e) {
    ThrowBadInput("cannot read EXR '" + path + "': " + e.what());
  }
  return out;
}

unsigned char EncodeSrgb8(float linear) {
  float x = std::isnan(linear) ? 0.0f : std::clamp(linear, 0.0f, 1.0f);
  float s = x <= 0.0031308f ? 12.92f * x : 1.055f * std::pow(x, 1.0f / 2.4f) - 0.055f;
  return static_cast<unsigned char>(std::lround(std::clamp(s, 0.0f, 1.0f) * 255.0f));
}

void WritePng(const std::string& path, int width, int height, std::span<const float> rgb) {
  OOC_CHECK(width > 0 && height > 0);
  OOC_CHECK(rgb.size() == 3 * std::size_t(width) * std::size_t(height));
  std::vector<unsigned char> bytes(rgb.size());
  for (std::size_t i = 0; i < rgb.size(); ++i) bytes[i] = EncodeSrgb8(rgb[i]);
  png_image image{};
  image.version = PNG_IMAGE_VERSION;
  image.width = png_uint_32(width);
  image.height = png_uint_32(height);
  image.format = PNG_FORMAT_RGB;  // 8-bit non-linear: libpng also writes an sRGB chunk
  CheckRegularOutput(path, "PNG preview");
  const std::string temp = TempName(path);
  const int ok =
      png_image_write_to_file(&image, temp.c_str(), 0, bytes.data(), png_int_32(3 * width), nullptr);
  if (!ok || PNG_IMAGE_FAILED(image)) {
    std::string message = image.message[0] ? image.message : "unknown libpng error";
    png_image_free(&image);
    RemoveQuietly(temp);
    ThrowWriteFailure("cannot write PNG '" + path + "': " + message);
  }
  png_image_free(&image);
  CommitTemp(temp, path);
}

}  // namespace ooc::shade
