// The framebuffer: each pixel averages its samples' radiance (the box filter of the view's
// primary samples; each sample carries weight 1/spp) and adds the radiance of emitters seen
// directly (front side, or both sides for double-sided materials).
#version 460
#extension GL_GOOGLE_include_directive : require

#include "ooc/format/layout.h"
#include "shading_layout.glsl"
#include "workgroup.glsl"

layout(std430, set = 0, binding = 0) readonly buffer Samples { SurfaceSample samples[]; };
layout(std430, set = 0, binding = 1) readonly buffer Materials { Material materials[]; };
layout(std430, set = 0, binding = 2) readonly buffer Accum { SampleAccum accum[]; };
layout(std430, set = 0, binding = 3) readonly buffer PixelOffsets { uint pixel_offsets[]; };
layout(std430, set = 0, binding = 4) readonly buffer PixelSamples { uint pixel_samples[]; };
layout(std430, set = 0, binding = 5) writeonly buffer Framebuffer { float framebuffer[]; };

layout(push_constant) uniform Push { ResolveParams params; };

layout(local_size_x = kShadingLocalSize) in;

void main() {
  uint group = RemappedWorkgroup(params.group_count, params.group_multiplier);
  uint pixel = group * kShadingLocalSize + gl_LocalInvocationID.x;
  if (pixel >= params.width * params.height) return;
  vec3 c = vec3(0.0);
  for (uint k = pixel_offsets[pixel]; k < pixel_offsets[pixel + 1u]; ++k) {
    uint s = pixel_samples[k];
    SurfaceSample smp = samples[s];
    SampleAccum a = accum[s];
    vec3 l = vec3(a.radiance[0], a.radiance[1], a.radiance[2]);
    Material m = materials[smp.material & kSampleMaterialMask];
    bool front = (smp.material & kSampleBackFace) == 0u;
    if ((params.flags & kResolveVisibleEmitters) != 0u && (m.flags & kMaterialEmissive) != 0u &&
        (front || (m.flags & kMaterialDoubleSided) != 0u))
      l += vec3(m.emission[0], m.emission[1], m.emission[2]);
    c += smp.weight * l;
  }
  framebuffer[3u * pixel + 0u] = c.x;
  framebuffer[3u * pixel + 1u] = c.y;
  framebuffer[3u * pixel + 2u] = c.z;
}
