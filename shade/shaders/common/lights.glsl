// Light-block access and the VPL contribution of prep/include/ooc/prep/lights/vpl.h, for the shading
// kernels. A light block is a light-tree payload (layout::LightTreeHeader + SoA arrays) bound
// as raw words; its node_index[2k + 1] is the representative leaf of node k (prep's
// ExtractLightBlock orders children so that a node's first leaf is its power-proportional
// representative, [Walter 2005]).
//
// Needs: `usamplerBuffer light_texels` (R32UI) declared by the includer, ooc/format/layout.h.
#ifndef OOC_SHADE_LIGHTS_GLSL
#define OOC_SHADE_LIGHTS_GLSL

const float kPi = 3.14159265358979;
// Whether the light block may hold spot or directional VPLs: the host compiles the kernels
// without their code for blocks that have none (lavapipe runs every branch masked, so that
// code cost SAMPLELIGHTCUTS about a third of its time on a scene of cosine emitters).
layout(constant_id = 5) const bool kOrientedEmitters = true;
// Cone codes of prep/include/ooc/prep/lights/light_tree.h.
const float kConeRefineBelow = -2.5;  // cos < this: a spot/directional VPL below, no bound

// Format 1.5's compact light blocks (layout::kLightTreeCompact, docs/format.md §1.9.1) keep the
// full layout's array slots with other contents; each accessor reads either layout.
// The renderer specializes the kernels for the archive's layout (required feature bit 3: every
// light block of the archive is compact), so the other layout's code is compiled out.
layout(constant_id = 6) const bool kCompactLights = false;
bool LbCompact() { return kCompactLights; }

uint LbWord(uint i) { return texelFetch(light_texels, int(i)).x; }
float LbFloat(uint i) { return uintBitsToFloat(LbWord(i)); }
#ifdef OOC_LB_CACHED_HEADER
// A kernel that defines OOC_LB_CACHED_HEADER reads the header's first 14 words once
// (LbCacheHeader, at its start, before any other accessor) instead of at every access: on
// lavapipe each texelFetch is a call and a gather, and the accessors otherwise fetched a header
// word for every array they read (a fifth of SAMPLELIGHTCUTS' fetches). The three shading
// kernels do.
uint lb_header[14];
float lb_constants[7];
void LbCacheHeader() {
  for (uint f = 0u; f < 14u; ++f) lb_header[f] = LbWord(f);
  if (kCompactLights)
    for (uint k = 0u; k < 7u; ++k) lb_constants[k] = uintBitsToFloat(LbWord((lb_header[11] >> 2) + k));
}
uint LbHeaderWord(uint i) { return lb_header[i]; }
#else
void LbCacheHeader() {}
uint LbHeaderWord(uint i) { return LbWord(i); }
#endif
uint LbLeafCount() { return LbHeaderWord(0u); }
uint LbInternalCount() { return LbHeaderWord(1u); }
// Word offsets of the arrays (the header stores byte offsets).
uint LbArray(uint field) { return LbHeaderWord(field) >> 2; }
vec3 LbVec3(uint field, uint index) {
  uint o = LbArray(field) + 3u * index;
  return vec3(LbFloat(o), LbFloat(o + 1u), LbFloat(o + 2u));
}
// The compact block's constants (slot 11): box origin xyz, box step xyz, energy scale; with
// OOC_LB_CACHED_HEADER read once with the header (every node box reads six of them).
#ifdef OOC_LB_CACHED_HEADER
float LbConstant(uint k) { return lb_constants[k]; }
#else
float LbConstant(uint k) { return LbFloat(LbArray(11u) + k); }
#endif
// An octahedral code of `levels` steps per axis → unit vector (ooc/format/octahedral.h's OctDecode).
vec3 CompactUnitVector(uint qu, uint qv, float levels) {
  float u = float(qu) / levels * 2.0 - 1.0;
  float v = float(qv) / levels * 2.0 - 1.0;
  float z = 1.0 - abs(u) - abs(v);
  if (z < 0.0) {
    float pu = (1.0 - abs(v)) * (u >= 0.0 ? 1.0 : -1.0);
    float pv = (1.0 - abs(u)) * (v >= 0.0 ? 1.0 : -1.0);
    u = pu;
    v = pv;
  }
  return normalize(vec3(u, v, z));
}
// A compact leaf's energy word (RGB9E5) times the block's energy scale, and its normal word.
vec3 CompactLeafEnergy(uint w, float scale) {
  float p = uintBitsToFloat(((w >> 27) + 103u) << 23);  // 2^(exponent - 24), exactly
  return vec3(float(w & 511u), float((w >> 9) & 511u), float((w >> 18) & 511u)) * p * scale;
}
vec3 CompactLeafNormal(uint w) {
  if ((w & kCompactNormalZero) != 0u) return vec3(0.0);
  return CompactUnitVector(w & 0x7FFFu, (w >> 15) & 0x7FFFu, 32767.0);
}
vec3 LeafEnergy(uint i) {
  if (!LbCompact()) return LbVec3(4u, i);
  return CompactLeafEnergy(LbWord(LbArray(4u) + i), LbConstant(6u));
}
vec3 LeafPosition(uint i) { return LbVec3(5u, i); }
vec3 LeafNormal(uint i) {
  if (!LbCompact() || (LbHeaderWord(3u) & kLightTreeRawNormals) != 0u) return LbVec3(6u, i);
  return CompactLeafNormal(LbWord(LbArray(6u) + i));
}
vec3 NodeEnergy(uint j) { return LbVec3(7u, j); }
vec4 NodeCone(uint j) {
  if (LbCompact()) {
    uint c = LbArray(8u) + 2u * j, axis = LbWord(c);
    return vec4(CompactUnitVector(axis & 0xFFFFu, axis >> 16, 65535.0), LbFloat(c + 1u));
  }
  uint o = LbArray(8u) + 4u * j;
  return vec4(LbFloat(o), LbFloat(o + 1u), LbFloat(o + 2u), LbFloat(o + 3u));
}
// Node j's box. Compact: six 16-bit steps from the block's box origin in three words (lo.x lo.y,
// lo.z hi.x, hi.y hi.z, low half first), each word read once.
void NodeBox(uint j, out vec3 lo, out vec3 hi) {
  if (LbCompact()) {
    uint o = LbArray(9u) + 3u * j;
    uint w0 = LbWord(o), w1 = LbWord(o + 1u), w2 = LbWord(o + 2u);
    vec3 origin = vec3(LbConstant(0u), LbConstant(1u), LbConstant(2u));
    vec3 step = vec3(LbConstant(3u), LbConstant(4u), LbConstant(5u));
    lo = origin + vec3(uvec3(w0 & 0xFFFFu, w0 >> 16, w1 & 0xFFFFu)) * step;
    hi = origin + vec3(uvec3(w1 >> 16, w2 & 0xFFFFu, w2 >> 16)) * step;
    return;
  }
  uint o = LbArray(9u) + 6u * j;
  lo = vec3(LbFloat(o), LbFloat(o + 1u), LbFloat(o + 2u));
  hi = vec3(LbFloat(o + 3u), LbFloat(o + 4u), LbFloat(o + 5u));
}
// Compact links of node j: word 0 child 1, word 1 the first leaf (| kCompactFirstChildLeaf when
// it is child 0; otherwise child 0 is node j + 1, the pre-order successor).
uint NodeChild(uint j, uint k) {
  if (!LbCompact()) return LbWord(LbArray(10u) + 2u * j + k);
  uint o = LbArray(10u) + 2u * j;
  if (k == 1u) return LbWord(o);
  uint w = LbWord(o + 1u);
  return (w & kCompactFirstChildLeaf) != 0u ? (kLightLeafBit | (w & ~kCompactFirstChildLeaf)) : j + 1u;
}
// The representative leaf of an internal node (its first leaf).
uint NodeRepresentative(uint j) {
  if (LbCompact()) return LbWord(LbArray(10u) + 2u * j + 1u) & ~kCompactFirstChildLeaf;
  return LbWord(LbArray(12u) + 2u * (LbLeafCount() + j) + 1u);
}
uint NodeLeafCount(uint j) {
  if (!LbCompact()) return LbWord(LbArray(11u) + j);
  uint r = j;  // the last leaf: follow child 1 down
  while ((r & kLightLeafBit) == 0u) r = LbWord(LbArray(10u) + 2u * r);
  return (r & ~kLightLeafBit) - NodeRepresentative(j) + 1u;
}
// The representative leaf of any child reference.
uint RepresentativeLeaf(uint ref) { return (ref & kLightLeafBit) != 0u ? (ref & ~kLightLeafBit) : NodeRepresentative(ref); }
vec3 RefEnergy(uint ref) { return (ref & kLightLeafBit) != 0u ? LeafEnergy(ref & ~kLightLeafBit) : NodeEnergy(ref); }
// Format 1.2's optional leaf_bounce array (header word 13 = its byte offset, flag in word 3):
// whether the block has it, and a leaf's light-path bounce (0 = direct light). A compact block
// keeps one bit per leaf: 1 for any bounce.
bool LbHasLeafBounce() { return (LbHeaderWord(3u) & kLightTreeLeafBounce) != 0u; }
uint LeafBounce(uint i) {
  if (LbCompact()) return (LbWord(LbArray(13u) + (i >> 5)) >> (i & 31u)) & 1u;
  return LbWord(LbArray(13u) + i);
}

float Luminance(vec3 c) { return 0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z; }

// vpl.h's octahedral code → unit vector.
vec3 UnpackUnitVector(float code) {
  uint c = uint(clamp(code, 0.0, 16777215.0));
  return CompactUnitVector(c >> 12, c & 4095u, 4095.0);
}

float SpotFalloff(float c, float cos_outer, float cos_inner) {
  float s = 1.0 / max(0.001, cos_inner - cos_outer);
  float t = clamp((c - cos_outer) * s, 0.0, 1.0);
  return t * t;
}
float SpotSolidAngle(float cos_outer, float cos_inner) {
  float s = 1.0 / max(0.001, cos_inner - cos_outer);
  float ramp_end = cos_outer + 1.0 / s;
  float integral = ramp_end <= 1.0 ? (1.0 / s) / 3.0 + (1.0 - ramp_end)
                                   : s * s * (1.0 - cos_outer) * (1.0 - cos_outer) * (1.0 - cos_outer) / 3.0;
  return 2.0 * kPi * integral;
}

// A receiver: position, shading normal (toward the viewer), direction to the viewer, BRDF.
struct Receiver {
  vec3 p;
  vec3 n;
  vec3 wo;
  vec3 kd;        // Lambertian albedo
  vec3 ks;        // glossy lobe weight (0: diffuse only)
  float exponent; // Phong exponent of the glossy lobe
};

// The BRDF: Lambertian plus a normalised Phong lobe, (n + 2) / (2π) cos^n of the angle between
// wi and the mirror direction of wo.
vec3 EvalBrdf(Receiver r, vec3 wi) {
  vec3 f = r.kd * (1.0 / kPi);
#ifdef OOC_GLOSSY
  if (r.exponent > 0.0) {
    float c = max(0.0, dot(reflect(-r.wo, r.n), wi));
    f += r.ks * ((r.exponent + 2.0) / (2.0 * kPi) * pow(c, r.exponent));
  }
#endif
  return f;
}
// An upper bound of EvalBrdf over all directions (per channel).
vec3 BrdfUpperBound(Receiver r) {
  vec3 f = r.kd * (1.0 / kPi);
#ifdef OOC_GLOSSY
  if (r.exponent > 0.0) f += r.ks * ((r.exponent + 2.0) / (2.0 * kPi));
#endif
  return f;
}

// What one VPL (leaf) adds at r per unit of its energy, vpl.h's formulas with the geometry term
// bounded: d² is clamped from below to min_distance2 (which bounds G by 1 / min_distance2).
// Also returns the segment end for the shadow ray (the VPL's position, or the point on a
// directional light's disc) and, through `unclamped`, the same without the bound.
// VplUnitScale is its scalar factor and the light's direction wi, from the leaf's position y and
// normal code ny as already read (a kernel that needs them again, or reads them its own way,
// fetches them once): the contribution is EvalBrdf(r, wi) * scale (0 where the scale is), so at
// a diffuse receiver, whose BRDF is the same in every direction, two evaluations of one leaf
// differ only in the scale.
float VplUnitScale(Receiver r, vec3 y, vec3 ny, float min_distance2, out vec3 light_point, out float unclamped_scale,
                   out vec3 wi) {
  light_point = y;
  unclamped_scale = 1.0;
  wi = vec3(0.0);
  if (kOrientedEmitters && ny.x <= -2.0) {  // directional: normal = {-3, dir code, disc area}
    vec3 dir = UnpackUnitVector(ny.y);
    float cos_x = dot(r.n, -dir);
    if (cos_x <= 0.0) return 0.0;
    float t = dot(y - r.p, -dir);
    if (t <= 0.0) return 0.0;
    light_point = r.p - dir * t;
    wi = -dir;
    return cos_x / max(ny.z, 1e-30);
  }
  vec3 d = y - r.p;
  float d2 = dot(d, d);
  if (!(d2 > 0.0)) return 0.0;
  wi = d * inversesqrt(d2);
  float cos_x = dot(r.n, wi);
  if (cos_x <= 0.0) return 0.0;
  float emit;  // the emitter's angular factor per unit energy
  if (kOrientedEmitters && ny.x >= 2.0) {  // spot: normal = {3 + cos_outer, cos_inner, axis code}
    float cos_outer = ny.x - 3.0;
    vec3 axis = UnpackUnitVector(ny.z);
    emit = SpotFalloff(dot(axis, -wi), cos_outer, ny.y) / SpotSolidAngle(cos_outer, ny.y);
  } else if (dot(ny, ny) < 0.25) {  // isotropic point light
    emit = 1.0 / (4.0 * kPi);
  } else {  // cosine emitter (area-light and bounce VPLs)
    emit = max(0.0, dot(ny, -wi)) / kPi;
  }
  if (emit <= 0.0) return 0.0;
  float dc2 = max(d2, min_distance2);
  unclamped_scale = dc2 / d2;
  return emit * cos_x / dc2;
}
float LeafUnitScale(Receiver r, uint leaf, float min_distance2, out vec3 light_point, out float unclamped_scale, out vec3 wi) {
  return VplUnitScale(r, LeafPosition(leaf), LeafNormal(leaf), min_distance2, light_point, unclamped_scale, wi);
}
vec3 VplUnitContribution(Receiver r, vec3 y, vec3 ny, float min_distance2, out vec3 light_point,
                         out float unclamped_scale) {
  vec3 wi;
  float scale = VplUnitScale(r, y, ny, min_distance2, light_point, unclamped_scale, wi);
  return scale == 0.0 ? vec3(0.0) : EvalBrdf(r, wi) * scale;
}
vec3 LeafUnitContribution(Receiver r, uint leaf, float min_distance2, out vec3 light_point, out float unclamped_scale) {
  return VplUnitContribution(r, LeafPosition(leaf), LeafNormal(leaf), min_distance2, light_point, unclamped_scale);
}

// Walter's upper bound of a cluster's contribution per unit energy, with visibility bounded by
// 1: BRDF bound × bound of cos at the receiver over the box × bound of the emitters' angular
// factor from the normal cone / the minimum squared distance to the box (clamped like the
// estimate). Returns a huge value for nodes that must be refined (spot / directional below).
//
// Both angular bounds come from the box's bounding sphere as seen from the receiver: every
// direction to a point of the box is within beta = asin(radius / dist) of the direction u to
// the box's centre. So the receiver's cos is at most cos(max(0, phi - beta)), phi the angle
// between the normal and u; and the emitters' factor at most cos(max(0, psi - theta - beta)),
// psi the angle between the cone's axis and -u, theta the cone's half-angle. The cosines of
// those differences are formed from the cosines and sines directly, no acos, asin or cos
// (SAMPLELIGHTCUTS 0.108 against 0.154 s with them on lavapipe, the same cuts; docs/accuracy.md).
// A receiver cos bounded only by the tangent plane (0 or 1, as before 2026-12-25) kept refining
// clusters that lie at grazing angles to the receiver (the VPLs on the walls next to a wall
// sample), whose light is small.
vec3 ClusterUnitBound(Receiver r, uint node, float min_distance2) {
  vec4 cone = NodeCone(node);
  if (cone.w < kConeRefineBelow) return vec3(3.0e38);
  vec3 lo, hi;
  NodeBox(node, lo, hi);
  // cos at the receiver: 0 when the whole box is behind the tangent plane.
  vec3 far_corner = vec3(r.n.x > 0.0 ? hi.x : lo.x, r.n.y > 0.0 ? hi.y : lo.y, r.n.z > 0.0 ? hi.z : lo.z);
  if (dot(r.n, far_corner - r.p) <= 0.0) return vec3(0.0);
  vec3 nearest = clamp(r.p, lo, hi);
  vec3 to = nearest - r.p;
  float d2 = max(dot(to, to), min_distance2);
  float bound = 1.0 / kPi;  // bounds both cosine (cos/π) and isotropic (1/4π) emitters, times cos ≤ 1
  vec3 v = 0.5 * (lo + hi) - r.p;
  float dist2 = dot(v, v);
  float radius2 = 0.25 * dot(hi - lo, hi - lo);
  if (dist2 > radius2) {  // the receiver outside the sphere: the cone of directions to the box
    float inv_dist = inversesqrt(dist2);
    vec3 u = v * inv_dist;
    float sin_b = min(sqrt(radius2) * inv_dist, 1.0);
    float cos_b = sqrt(max(0.0, 1.0 - sin_b * sin_b));
    // The receiver: cos(phi - beta) where phi > beta.
    float cos_phi = clamp(dot(r.n, u), -1.0, 1.0);
    if (cos_phi < cos_b) {
      float c = cos_phi * cos_b + sqrt(max(0.0, 1.0 - cos_phi * cos_phi)) * sin_b;
      if (c <= 0.0) return vec3(0.0);
      bound *= c;
    }
    // The emitters: cos(psi - alpha), alpha = theta + beta, where psi > alpha (alpha < π, that
    // is cos theta > -cos beta; otherwise every direction is inside the widened cone).
    if (cone.w >= -1.0 && cone.w > -cos_b) {
      float cos_t = min(cone.w, 1.0);
      float sin_t = sqrt(max(0.0, 1.0 - cos_t * cos_t));
      float cos_a = cos_t * cos_b - sin_t * sin_b;
      float cos_psi = clamp(dot(cone.xyz, -u), -1.0, 1.0);
      if (cos_psi < cos_a) {
        float sin_a = max(0.0, sin_t * cos_b + cos_t * sin_b);
        float c = cos_psi * cos_a + sqrt(max(0.0, 1.0 - cos_psi * cos_psi)) * sin_a;
        if (c <= 0.0) return vec3(0.0);
        bound *= c;
      }
    }
  }
  return BrdfUpperBound(r) * (bound / d2);
}

#endif  // OOC_SHADE_LIGHTS_GLSL
