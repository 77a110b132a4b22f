// visibility_bvh4.comp with a node's hit leaf slots tested in one loop over their triangles
// (OOC_BVH4_LEAVES 1), for bench/shadow_ray_bench. See visibility_kernel.glsl.
#version 460
#extension GL_GOOGLE_include_directive : require
#define OOC_BVH_TEXEL_BUFFERS 1
#define OOC_VISIBILITY_BVH4 1
#define OOC_BVH4_LEAVES 1
#include "visibility_kernel.glsl"
