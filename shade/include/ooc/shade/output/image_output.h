// Image outputs of ooc-shade render: OpenEXR RGB with optional AOV
// layers, and a tonemapped 8-bit sRGB PNG preview (libpng).
#pragma once

#include <span>
#include <string>
#include <vector>

namespace ooc::shade {

// One extra single-channel float layer of an EXR: `name` is the full channel name, e.g.
// "cut_size", or "direct.R" / "direct.G" / "direct.B" for an RGB AOV layer "direct".
struct ExrChannel {
  std::string name;
  std::span<const float> values;  // width * height, row-major, top row first
};

enum class ExrPixelType { kFloat, kHalf };

// A string attribute of the EXR header (a shard's record, render.h).
struct ExrAttribute {
  std::string name, value;
};

// Writes `rgb` (3 * width * height floats, row-major, top row first) as channels R, G, B of
// `rgb_type`, plus `extra` as FLOAT channels, ZIP-compressed. Writes to a temporary file next
// to `path` and renames it, so an interrupted write never leaves a complete-looking file.
// Preconditions (checked): width, height > 0, sizes match, channel names unique and not
// R/G/B, attribute names not of the standard attributes. Throws Error(kWriteFailure) naming the
// path when the file cannot be written.
void WriteExr(const std::string& path, int width, int height, std::span<const float> rgb,
              std::span<const ExrChannel> extra = {}, ExrPixelType rgb_type = ExrPixelType::kFloat,
              std::span<const ExrAttribute> attributes = {});

struct ExrImage {
  int width = 0, height = 0;
  std::vector<float> rgb;  // 3 * width * height
  std::vector<std::string> channel_names;
};
// Reads R, G, B (missing channels read as 0) of an EXR of any pixel type as float. Throws
// Error(kBadInput) naming the path when it is missing or not a readable EXR. Safe on
// untrusted files as far as OpenEXR is.
ExrImage ReadExr(const std::string& path);
// Reads one channel by name as float (width * height). Throws Error(kBadInput) when the file
// or the channel is missing.
std::vector<float> ReadExrChannel(const std::string& path, const std::string& name);

// Every channel of an EXR as float planes, in the header's (alphabetical) order, and its string
// attributes. Throws Error(kBadInput) naming the path when it is missing or not a readable EXR.
struct ExrChannels {
  int width = 0, height = 0;
  std::vector<std::string> names;
  std::vector<std::vector<float>> planes;  // per name: width * height, row-major, top row first
  std::vector<ExrAttribute> attributes;    // the string attributes
};
ExrChannels ReadExrChannels(const std::string& path);

// Writes an 8-bit RGB PNG preview of linear `rgb` (3 * width * height floats): each value is
// clipped to [0, 1] (NaN -> 0), encoded with the sRGB transfer function and rounded. Temp file
// + rename as WriteExr. Throws Error(kWriteFailure) naming the path on failure.
void WritePng(const std::string& path, int width, int height, std::span<const float> rgb);

// The sRGB encoding of one linear value in [0, 1] -> [0, 255] (exposed for tests).
unsigned char EncodeSrgb8(float linear);

}  // namespace ooc::shade
