// visibility_bvh4.comp with each node's nearest hit child taken first (OOC_BVH4_ORDER 1), for
// bench/shadow_ray_bench's comparison of traversal orders. See visibility_kernel.glsl.
#version 460
#extension GL_GOOGLE_include_directive : require
#define OOC_BVH_TEXEL_BUFFERS 1
#define OOC_VISIBILITY_BVH4 1
#define OOC_BVH4_ORDER 1
#include "visibility_kernel.glsl"
