// VISIBILITYTEST over the chunk's 4-wide BVH (CollapseToBvh4) bound as texel buffers, the
// shading kernels' default (kBvhWidth). See visibility_kernel.glsl.
#version 460
#extension GL_GOOGLE_include_directive : require
#define OOC_BVH_TEXEL_BUFFERS 1
#define OOC_VISIBILITY_BVH4 1
#include "visibility_kernel.glsl"
