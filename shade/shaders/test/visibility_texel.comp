// VISIBILITYTEST with the chunk's nodes, refs and triangles bound as uniform texel buffers, as
// the shading kernels bind them (bvh_traverse.glsl's OOC_BVH_TEXEL_BUFFERS). See
// visibility_kernel.glsl.
#version 460
#extension GL_GOOGLE_include_directive : require
#define OOC_BVH_TEXEL_BUFFERS 1
#include "visibility_kernel.glsl"
