// The descriptor set shared by SAMPLELIGHTCUTS, the cut's VISIBILITYTEST and INTEGRATE (one
// pipeline layout for the three per-submatrix kernels), and the receiver of a sample.
//   0 samples (the view's, resident for the whole render)   1 materials
//   2 light block words                                     3 the cuts (the submatrix's state:
//     max_cut words per sample, kCutOccludedBit marking    4 per-sample accumulators
//     an occluded entry)
//   5, 6, 7 the mesh block's BVH nodes, refs, triangles     8 the mesh block's chunk records
#ifndef OOC_SHADE_SHADING_COMMON_GLSL
#define OOC_SHADE_SHADING_COMMON_GLSL

#extension GL_GOOGLE_include_directive : require

#include "ooc/format/layout.h"
#include "shading_layout.glsl"
#include "workgroup.glsl"

layout(std430, set = 0, binding = 0) readonly buffer Samples { SurfaceSample samples[]; };
layout(std430, set = 0, binding = 1) readonly buffer Materials { Material materials[]; };
layout(std430, set = 0, binding = 2) readonly buffer LightBlock { uint light_words[]; };
layout(std430, set = 0, binding = 3) buffer CutRefs { uint cut_refs[]; };
layout(std430, set = 0, binding = 4) buffer Accum { SampleAccum accum[]; };

layout(push_constant) uniform Push { ShadingParams params; };

#include "lights.glsl"

// Which sample of the submatrix this invocation shades (workgroups remapped, DESIGN §11).
uint LocalIndex() {
  uint group = RemappedWorkgroup(params.group_count, params.group_multiplier);
  return group * kShadingLocalSize + gl_LocalInvocationID.x;
}

Receiver MakeReceiver(uint sample_index) {
  SurfaceSample s = samples[sample_index];
  Receiver r;
  r.p = vec3(s.position[0], s.position[1], s.position[2]);
  r.n = vec3(s.normal[0], s.normal[1], s.normal[2]);
  r.wo = vec3(s.wo[0], s.wo[1], s.wo[2]);
  Material m = materials[s.material & kSampleMaterialMask];
  r.kd = vec3(m.diffuse[0], m.diffuse[1], m.diffuse[2]);
  r.ks = vec3(m.specular[0], m.specular[1], m.specular[2]);
  // Phong exponent equivalent to the roughness (Beckmann α ↔ n = 2/α² − 2).
  float alpha = max(m.roughness * m.roughness, 1e-3);
  r.exponent = (m.flags & kMaterialGlossy) != 0u ? max(2.0 / (alpha * alpha) - 2.0, 0.0) : 0.0;
  return r;
}

#endif  // OOC_SHADE_SHADING_COMMON_GLSL
