// visibility_bvh4_subgroup.comp with two rays a pass, one per half of the 8-lane subgroup
// (OOC_BVH_SUBGROUP_RAYS 2).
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
#define OOC_BVH_SUBGROUP_RAYS 2
#include "visibility_kernel.glsl"
