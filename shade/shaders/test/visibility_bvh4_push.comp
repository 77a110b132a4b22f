// visibility_bvh4.comp with a node's hit internal children pushed without a branch per slot
// (OOC_BVH4_ORDER 2), for bench/shadow_ray_bench and the tests. See visibility_kernel.glsl.
#version 460
#extension GL_GOOGLE_include_directive : require
#define OOC_BVH_TEXEL_BUFFERS 1
#define OOC_VISIBILITY_BVH4 1
#define OOC_BVH4_ORDER 2
#include "visibility_kernel.glsl"
