// The octahedral map's inverse [Meyer et al. 2010]: a code of `levels` steps per axis (qu, qv
// in 0..levels) to a unit vector, in float arithmetic exactly as the shading kernels decode it
// (lights.glsl's CompactUnitVector), so host and device see the same directions. Used by
// format 1.5's compact light blocks (15-bit normals, 16-bit cone axes) and by the VPL normal
// codes of prep/include/ooc/prep/lights/vpl.h (12 bits per axis).
#pragma once

#include <cmath>
#include <cstdint>

namespace ooc {

inline void OctDecode(std::uint32_t qu, std::uint32_t qv, float levels, float out[3]) {
  float u = float(qu) / levels * 2.0f - 1.0f;
  float v = float(qv) / levels * 2.0f - 1.0f;
  const float z = 1.0f - std::fabs(u) - std::fabs(v);
  if (z < 0.0f) {
    const float pu = (1.0f - std::fabs(v)) * (u >= 0.0f ? 1.0f : -1.0f);
    const float pv = (1.0f - std::fabs(u)) * (v >= 0.0f ? 1.0f : -1.0f);
    u = pu;
    v = pv;
  }
  const float len = std::sqrt(u * u + v * v + z * z);
  out[0] = u / len;
  out[1] = v / len;
  out[2] = z / len;
}

}  // namespace ooc
