// VISIBILITYTEST over the chunk's 4-wide BVH traversed by the whole subgroup one ray at a time, the
// lanes on the node's slots (OccludedInChunk4Subgroup), for bench/shadow_ray_bench and the tests.
// See visibility_kernel.glsl.
#version 460
#extension GL_GOOGLE_include_directive : require
#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_ballot : require
#extension GL_KHR_shader_subgroup_shuffle : require
#define OOC_BVH_TEXEL_BUFFERS 1
#define OOC_BVH_SUBGROUP 1
#define OOC_VISIBILITY_BVH4 1
#define OOC_VISIBILITY_SUBGROUP 1
#include "visibility_kernel.glsl"
