// visibility_bvh4_slots.comp with the SIMD utilization counters (OOC_BVH_SIMD_COUNTERS) in
// binding 5, for bench/shadow_ray_bench. See visibility_kernel.glsl.
#version 460
#extension GL_GOOGLE_include_directive : require
#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_ballot : require
#extension GL_KHR_shader_subgroup_shuffle : require
#define OOC_BVH_TEXEL_BUFFERS 1
#define OOC_BVH_SUBGROUP 1
#define OOC_VISIBILITY_BVH4 1
#define OOC_BVH4_LEAVES 0
#define OOC_BVH_SIMD_COUNTERS 1
#include "visibility_kernel.glsl"
