// A virtual point light (VPL) and the exact contribution the shade side computes from it.
//
// The struct is the 36-byte light-tree leaf of the paper's "Data Layout of
// Hierarchies" (energy, position, normal; see
// layout::LightTreeHeader), so a VPL goes from generation through the out-of-core sort into a
// chunk without any side table. Four kinds of emitter share those 36 bytes; the kind is read
// from the normal field (VplKindOf), which for a real surface is a unit vector.
//
// energy is always RGB *power* in W, the quantity the light tree sums per cluster. With a
// receiver x (shading normal n_x, BRDF f_r(x, wo, wi)), y = position, d = |y - x|,
// wi = (y - x) / d, V = visibility of the segment x–y, cos_x = max(0, dot(n_x, wi)), the
// radiance a VPL adds toward wo is
//
//   kCosine       L = f_r · energy · max(0, dot(n_y, -wi)) / (π d²) · cos_x · V
//                 A Lambertian (cosine) emitter of power `energy` with unit normal n_y =
//                 normal. Used for direct-light VPLs on emissive triangles AND for bounce
//                 VPLs: a bounce VPL's energy already has the diffuse albedo ρ of its
//                 surface folded in (energy = path throughput arriving at y × ρ, the power
//                 y re-emits), and the Lambertian lobe ρ/π is therefore the 1/π above. The
//                 shade side never looks up the material at y. (A bounce VPL reflects only
//                 the diffuse part of its material: the leaf has no incoming direction.)
//   kIsotropic    L = f_r · energy / (4π d²) · cos_x · V
//                 A point light (normal == 0 0 0); energy = 4π · intensity.
//   kSpot         L = f_r · (energy / SpotSolidAngle(cos_outer, cos_inner))
//                       · SpotFalloff(dot(axis, -wi), cos_outer, cos_inner) / d² · cos_x · V
//                 A KHR_lights_punctual spot; energy = intensity · SpotSolidAngle, the
//                 power it really emits. normal = {3 + cos_outer, cos_inner, axis code}:
//                 normal[0] >= 2 marks a spot (a unit normal cannot have it), the axis (the
//                 direction the light shines) is octahedral-packed into an integer-valued
//                 float (PackUnitVector), exact in any float32 pipeline.
//   kDirectional  L = f_r · (energy / disc_area) · max(0, dot(n_x, -dir)) · V'
//                 A directional light; energy = irradiance · disc_area, the power through
//                 the disc of radius r (the scene's bounding sphere) outside the scene from
//                 which its light paths start; position = the disc's centre.
//                 normal = {-3, dir code, disc_area}: normal[0] <= -2 marks it, dir is the
//                 direction light travels (PackUnitVector). V' is the visibility of the ray
//                 from x toward -dir up to the disc plane, t_max = dot(position - x, -dir);
//                 no 1/d² term.
//
// For lightcut error bounds: a light-tree node cone with cos >= -1 holds cosine emitters only;
// kConeAllDirections (-2) means "any direction" and the subtree may also hold isotropic
// emitters (whose energy-normalised intensity 1/(4π) is below the cosine bound 1/π, so the
// usual bound with the angular term set to 1 stays valid); kConeRefine (-3) means the subtree
// holds a spot or directional VPL, for which no distance/cone bound of the cluster holds: such
// a node must be refined, never used as a cut representative (there is one such VPL per
// punctual light, so the extra refinement is small). See light_tree.h.
#pragma once

#include <cmath>
#include <cstdint>

#include "ooc/format/octahedral.h"

namespace ooc::prep {

struct Vpl {
  float position[3];
  float normal[3];  // unit normal (kCosine) or the encodings above
  float energy[3];  // RGB power in W
};
static_assert(sizeof(Vpl) == 36, "a VPL is the 36-byte light-tree leaf");

enum class VplKind : std::uint32_t { kCosine, kIsotropic, kSpot, kDirectional };

inline constexpr float kPi = 3.14159265358979323846f;

// Reads the kind from a VPL normal field (thresholds halfway between the encodings, so float
// noise on a unit normal never changes the kind).
inline VplKind VplKindOf(const float normal[3]) {
  if (normal[0] >= 2.0f) return VplKind::kSpot;
  if (normal[0] <= -2.0f) return VplKind::kDirectional;
  const float n2 = normal[0] * normal[0] + normal[1] * normal[1] + normal[2] * normal[2];
  return n2 < 0.25f ? VplKind::kIsotropic : VplKind::kCosine;
}

// Octahedral packing of a unit vector into an integer-valued float: code = iu * 4096 + iv with
// iu, iv in [0, 4095] the octahedral coordinates quantised on [-1, 1] (about 0.05° of error).
// Integers below 2^24 are exact in float32, so the code survives any float pipeline.
inline float PackUnitVector(const float d[3]) {
  const float l1 = std::fabs(d[0]) + std::fabs(d[1]) + std::fabs(d[2]);
  float u = l1 > 0 ? d[0] / l1 : 0.0f, v = l1 > 0 ? d[1] / l1 : 0.0f;
  if (l1 > 0 && d[2] < 0) {
    const float pu = (1.0f - std::fabs(v)) * (u >= 0 ? 1.0f : -1.0f);
    const float pv = (1.0f - std::fabs(u)) * (v >= 0 ? 1.0f : -1.0f);
    u = pu;
    v = pv;
  }
  auto quantise = [](float x) {
    const float q = std::round((x * 0.5f + 0.5f) * 4095.0f);
    return q < 0 ? 0u : q > 4095 ? 4095u : std::uint32_t(q);
  };
  return float(quantise(u) * 4096u + quantise(v));
}

// Inverse of PackUnitVector (GLSL: iu = floor(code / 4096), iv = code - 4096 iu, then the
// same arithmetic). Returns a unit vector.
inline void UnpackUnitVector(float code, float d[3]) {
  const std::uint32_t c = code <= 0 ? 0u : code >= 16777215.0f ? 16777215u : std::uint32_t(code);
  OctDecode(c >> 12, c & 4095u, 4095.0f, d);
}

// KHR_lights_punctual's recommended spot falloff: t = clamp((c - cos_outer) * s, 0, 1) with
// s = 1 / max(0.001, cos_inner - cos_outer), falloff = t². c = cosine to the spot axis.
inline float SpotFalloff(float c, float cos_outer, float cos_inner) {
  const float s = 1.0f / std::fmax(0.001f, cos_inner - cos_outer);
  const float t = std::fmin(1.0f, std::fmax(0.0f, (c - cos_outer) * s));
  return t * t;
}

// ∫ SpotFalloff dω over the sphere (sr): the spot's power per unit intensity.
inline float SpotSolidAngle(float cos_outer, float cos_inner) {
  const double co = cos_outer;
  const double s = 1.0 / std::fmax(0.001, double(cos_inner) - co);
  const double ramp_end = co + 1.0 / s;  // where the falloff reaches 1
  double integral;                       // ∫_{co}^{1} falloff(c) dc
  if (ramp_end <= 1.0) {
    integral = (1.0 / s) / 3.0 + (1.0 - ramp_end);
  } else {
    integral = s * s * (1.0 - co) * (1.0 - co) * (1.0 - co) / 3.0;
  }
  return float(2.0 * 3.14159265358979323846 * integral);
}

// Builders of the encoded VPLs (position and energy are the caller's).
inline void EncodeSpotNormal(const float axis[3], float cos_outer, float cos_inner, float normal[3]) {
  normal[0] = 3.0f + cos_outer;
  normal[1] = cos_inner;
  normal[2] = PackUnitVector(axis);
}
inline void EncodeDirectionalNormal(const float dir[3], float disc_area, float normal[3]) {
  normal[0] = -3.0f;
  normal[1] = PackUnitVector(dir);
  normal[2] = disc_area;
}

}  // namespace ooc::prep
