// RGB9E5: three non-negative floats in one 32-bit word, three 9-bit mantissas sharing a 5-bit
// exponent (the packing of OpenGL's EXT_texture_shared_exponent and Vulkan's
// VK_FORMAT_E5B9G9R9_UFLOAT_PACK32): bits 0-8 red, 9-17 green, 18-26 blue, 27-31 the exponent.
// A channel is mantissa × 2^(exponent − 24). Each channel is within half a unit of the largest
// channel's 9-bit mantissa (relative error ≤ 2^-9 of the largest channel), and 1.0 is exact.
// The shading kernels decode it the same way (shade/shaders/common/shading_common.glsl).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace ooc {

inline constexpr float kRgb9e5Max = 65408.0f;  // (511 / 512) × 2^16, the largest encodable value

// Negative values and NaN become 0, values above kRgb9e5Max are clamped to it.
inline std::uint32_t EncodeRgb9e5(float r, float g, float b) {
  auto clamp = [](float v) { return v > 0 ? std::min(v, kRgb9e5Max) : 0.0f; };  // NaN fails v > 0
  const float rc = clamp(r), gc = clamp(g), bc = clamp(b);
  const float maxc = std::max({rc, gc, bc});
  if (maxc == 0) return 0;
  // The exponent of the largest channel, so that its mantissa lands in [256, 512).
  int exp = std::max(-16, int(std::floor(std::log2(maxc)))) + 16;
  double denom = std::ldexp(1.0, exp - 24);
  if (std::floor(maxc / denom + 0.5) >= 512.0) {  // rounding reached the next power of two
    denom *= 2;
    ++exp;
  }
  auto mantissa = [&](float v) { return std::uint32_t(std::min(511.0, std::floor(v / denom + 0.5))); };
  return mantissa(rc) | mantissa(gc) << 9 | mantissa(bc) << 18 | std::uint32_t(exp) << 27;
}

inline void DecodeRgb9e5(std::uint32_t bits, float rgb[3]) {
  const float scale = std::ldexp(1.0f, int(bits >> 27) - 24);
  rgb[0] = float(bits & 511u) * scale;
  rgb[1] = float((bits >> 9) & 511u) * scale;
  rgb[2] = float((bits >> 18) & 511u) * scale;
}

}  // namespace ooc
