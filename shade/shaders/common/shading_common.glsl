// The descriptor set shared by SAMPLELIGHTCUTS, the cut's VISIBILITYTEST and INTEGRATE (one
// pipeline layout for the three per-submatrix kernels), and the receiver of a sample.
//   0 samples (the view's, resident for the whole render)   1 materials
//   2 light block words (0-2 texel buffers)                 3 the cuts (the submatrix's state:
//     max_cut entries per sample, 32- or 16-bit            4 per-sample accumulators
//     (shading_layout.glsl), occluded ones marked)
//   5, 6, 7 the mesh block's BVH nodes, refs, triangles     8 the mesh block's chunk records
//     (5-8 texel buffers, declared by VISIBILITYTEST only)
//   9 with kShadingCutBits: the state's occlusion bits (3 is then the shared cut scratch)
//  10 the work counters (kWork*, 64-bit sums as word pairs)
//  11 the samples' texture colours (RGB9E5, an R32UI texel buffer), read only when the
//     kTextures specialization constant is set (the `textures` effect)
#ifndef OOC_SHADE_SHADING_COMMON_GLSL
#define OOC_SHADE_SHADING_COMMON_GLSL

#extension GL_GOOGLE_include_directive : require

#include "ooc/format/layout.h"
#include "shading_layout.glsl"
#include "workgroup.glsl"

// Samples (3 RGBA32F texels each: position + material, normal + pixel, wo + weight) and
// materials (3 RGBA32F texels each) are texel buffers too, like the light block below.
layout(set = 0, binding = 0) uniform samplerBuffer sample_texels;
layout(set = 0, binding = 1) uniform samplerBuffer material_texels;
// The light block is read as an R32UI texel buffer: texelFetch is what lavapipe serves fastest
// (bvh_traverse.glsl), and a GPU reads it through its texture cache.
layout(set = 0, binding = 2) uniform usamplerBuffer light_texels;
layout(std430, set = 0, binding = 3) buffer CutRefs { uint cut_refs[]; };
layout(std430, set = 0, binding = 4) buffer Accum { SampleAccum accum[]; };
layout(std430, set = 0, binding = 9) buffer CutBits { uint cut_bits[]; };
layout(std430, set = 0, binding = 10) buffer WorkCounters { uint work_counters[]; };
layout(set = 0, binding = 11) uniform usamplerBuffer texture_color_texels;

// The `textures` effect: each sample's diffuse colour is its material's times the sample's
// texture colour (the view chunk's kViewTextureColor array). Off, the kernels are those of an
// untextured scene: the array is never read and the material's colour is used as is.
layout(constant_id = 2) const bool kTextures = false;

// RGB9E5 (ooc/format/rgb9e5.h): 9-bit mantissas in bits 0-8, 9-17, 18-26, the shared exponent
// in 27-31; a channel is mantissa × 2^(exponent − 24).
vec3 DecodeRgb9e5(uint bits) {
  return vec3(float(bits & 511u), float((bits >> 9) & 511u), float((bits >> 18) & 511u)) *
         exp2(float(int(bits >> 27) - 24));
}

layout(push_constant) uniform Push { ShadingParams params; };

#include "lights.glsl"

// The state's cut entries, whatever their width (shading_layout.glsl). `slot` is
// sample * max_cut + entry; a word is a full reference (kLightLeafBit for a leaf) with
// kCutOccludedBit once occluded, or kNoLight.
bool NarrowCut() { return (params.flags & kShadingNarrowCut) != 0u; }

uint NarrowEntry(uint word) {
  if (word == kNoLight) return kNarrowNone;
  return (word & kNarrowIndexMask) | ((word & kLightLeafBit) != 0u ? kNarrowLeaf : 0u) |
         ((word & kCutOccludedBit) != 0u ? kNarrowOccluded : 0u);
}

uint WordOfNarrow(uint e) {
  if (e == kNarrowNone) return kNoLight;
  return (e & kNarrowIndexMask) | ((e & kNarrowLeaf) != 0u ? kLightLeafBit : 0u) |
         ((e & kNarrowOccluded) != 0u ? kCutOccludedBit : 0u);
}

// Whether the render keeps recomputed cuts at all (the host sets it per render, for every
// kernel): off, the occlusion-bit paths are compiled out. lavapipe runs both sides of every
// branch with a lane mask, so code behind a runtime flag costs its instructions even when no
// lane takes it.
layout(constant_id = 3) const bool kCutBitsState = true;
bool RecomputedCut() { return kCutBitsState && (params.flags & kShadingCutBits) != 0u; }

// The occlusion bit of `slot` under kShadingCutBits: its word in cut_bits and its mask.
uint CutBitWordCount() { return (params.max_cut + kCutBitsPerWord - 1u) / kCutBitsPerWord; }
uint CutBitWord(uint slot) {
  uint i = slot / params.max_cut;
  return i * CutBitWordCount() + (slot - i * params.max_cut) / kCutBitsPerWord;
}
uint CutBitMask(uint slot) { return 1u << ((slot % params.max_cut) % kCutBitsPerWord); }

uint EntryWord(uint slot) {
  if (!NarrowCut()) return cut_refs[slot];
  return WordOfNarrow((cut_refs[slot >> 1] >> ((slot & 1u) * 16u)) & 0xFFFFu);
}

uint CutWord(uint slot) {
  uint word = EntryWord(slot);
  if (RecomputedCut() && word != kNoLight && (cut_bits[CutBitWord(slot)] & CutBitMask(slot)) != 0u) word |= kCutOccludedBit;
  return word;
}

// The same, read atomically: for VISIBILITYTEST, where another invocation may mark the other half
// of the word (narrow entries) or another bit of the word (kShadingCutBits) at the same time.
uint CutWordAtomic(uint slot) {
  if (RecomputedCut()) {
    uint word = EntryWord(slot);  // the scratch: only SAMPLELIGHTCUTS writes it
    if (word != kNoLight && (atomicOr(cut_bits[CutBitWord(slot)], 0u) & CutBitMask(slot)) != 0u) word |= kCutOccludedBit;
    return word;
  }
  if (!NarrowCut()) return cut_refs[slot];
  return WordOfNarrow((atomicOr(cut_refs[slot >> 1], 0u) >> ((slot & 1u) * 16u)) & 0xFFFFu);
}

// SAMPLELIGHTCUTS at a submatrix's first vertex under kShadingCutBits: sample i's flags start clear.
void ClearCutBits(uint i) {
  if (!RecomputedCut() || (params.flags & kShadingFirstVisit) == 0u) return;
  for (uint w = 0u; w < CutBitWordCount(); ++w) cut_bits[i * CutBitWordCount() + w] = 0u;
}

// Only SAMPLELIGHTCUTS stores, one invocation per sample over all of its entries (whole words
// when narrow, the capacity being even), so the read-modify-write of a half cannot race.
void StoreCutEntry(uint slot, uint word) {
  if (!NarrowCut()) {
    cut_refs[slot] = word;
    return;
  }
  uint shift = (slot & 1u) * 16u;
  cut_refs[slot >> 1] = (cut_refs[slot >> 1] & ~(0xFFFFu << shift)) | (NarrowEntry(word) << shift);
}

void MarkCutOccluded(uint slot, uint word) {
  if (RecomputedCut()) {
    atomicOr(cut_bits[CutBitWord(slot)], CutBitMask(slot));
    return;
  }
  if (!NarrowCut()) {
    cut_refs[slot] = word | kCutOccludedBit;  // each 32-bit entry has one invocation
    return;
  }
  atomicOr(cut_refs[slot >> 1], kNarrowOccluded << ((slot & 1u) * 16u));
}

// Adds n to work counter `counter`: the low word, then the carry into the high word.
void CountWork(uint counter, uint n) {
  if (n == 0u) return;
  uint old = atomicAdd(work_counters[2u * counter], n);
  if (old + n < old) atomicAdd(work_counters[2u * counter + 1u], 1u);
}

// Which sample of the submatrix this invocation shades (workgroups remapped, workgroup.glsl).
uint LocalIndex() {
  uint group = RemappedWorkgroup(params.group_count, params.group_multiplier, params.group_offset);
  return group * kShadingLocalSize + gl_LocalInvocationID.x;
}

Receiver MakeReceiver(uint sample_index) {
  vec4 s0 = texelFetch(sample_texels, int(3u * sample_index));       // position, material
  vec4 s1 = texelFetch(sample_texels, int(3u * sample_index + 1u));  // normal, pixel
  vec4 s2 = texelFetch(sample_texels, int(3u * sample_index + 2u));  // wo, weight
  Receiver r;
  r.p = s0.xyz;
  r.n = s1.xyz;
  r.wo = s2.xyz;
  uint material = floatBitsToUint(s0.w) & kSampleMaterialMask;
  vec4 m0 = texelFetch(material_texels, int(3u * material));       // diffuse, roughness
  vec4 m1 = texelFetch(material_texels, int(3u * material + 1u));  // specular, flags
  r.kd = m0.xyz;
  if (kTextures) r.kd *= DecodeRgb9e5(texelFetch(texture_color_texels, int(sample_index)).x);
  r.ks = m1.xyz;
  // Phong exponent equivalent to the roughness (Beckmann α ↔ n = 2/α² − 2).
  float alpha = max(m0.w * m0.w, 1e-3);
  r.exponent = (floatBitsToUint(m1.w) & kMaterialGlossy) != 0u ? max(2.0 / (alpha * alpha) - 2.0, 0.0) : 0.0;
  return r;
}

#endif  // OOC_SHADE_SHADING_COMMON_GLSL
