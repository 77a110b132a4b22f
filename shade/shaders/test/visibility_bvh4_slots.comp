// visibility_bvh4.comp with a node's hit leaf slots tested one after the other, each in its own
// triangle loop (OOC_BVH4_LEAVES 0, the traversal before the one-loop default), for
// bench/shadow_ray_bench and the tests. See visibility_kernel.glsl.
#version 460
#extension GL_GOOGLE_include_directive : require
#define OOC_BVH_TEXEL_BUFFERS 1
#define OOC_VISIBILITY_BVH4 1
#define OOC_BVH4_LEAVES 0
#include "visibility_kernel.glsl"
