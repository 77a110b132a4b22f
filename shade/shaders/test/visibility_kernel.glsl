// VISIBILITYTEST (Algorithm 3 line 12 of the paper): one thread per shadow-ray segment against one
// geometry chunk. The occlusion flags are OR-accumulated: a segment already occluded by an
// earlier chunk (or mesh block) is skipped and stays occluded, so dispatching the chunks of a
// submatrix's mesh blocks in turn computes visibility as the AND over all of them.
//
// Bindings (set 0): 0 nodes, 1 refs, 2 triangles (bvh_traverse.glsl), 3 segments, 4 occlusion.
// Push constants: VisibilityParams. Included by visibility.comp and visibility_f64.comp, which
// differ only in OOC_WATERTIGHT_FLOAT64, by visibility_texel.comp (texel buffers) and by
// visibility_bvh4*.comp (texel buffers holding the chunk's 4-wide BVH, OOC_VISIBILITY_BVH4;
// node_count counts Bvh4Nodes).
#extension GL_GOOGLE_include_directive : require

#include "ooc/format/layout.h"
#include "visibility_layout.glsl"
#include "bvh_traverse.glsl"
#include "workgroup.glsl"

layout(local_size_x = kVisibilityLocalSize, local_size_y = 1, local_size_z = 1) in;

layout(std430, set = 0, binding = 3) readonly buffer Segments {
  ShadowSegment segments[];
};
layout(std430, set = 0, binding = 4) buffer Occlusion {
  uint occlusion[];
};
layout(push_constant) uniform Push {
  VisibilityParams params;
};

#ifdef OOC_BVH_SIMD_COUNTERS
// The SIMD utilization counters (bvh_traverse.glsl), summed over the dispatch: subgroups, their
// lanes with a segment, node-loop turns and active lanes in them, leaf-loop turns and lanes,
// nodes visited, triangles tested.
layout(std430, set = 0, binding = 5) buffer SimdCounters {
  uint simd_counters[8];
};
#endif

void main() {
  uint group = RemappedWorkgroup(params.group_count, params.group_multiplier);
  uint i = group * kVisibilityLocalSize + gl_LocalInvocationID.x;
#ifdef OOC_VISIBILITY_SUBGROUP
  // Every lane takes part in the cooperative traversal, with a segment or without.
  bool traced = i < params.segment_count && occlusion[i] == 0u;
  vec3 org = vec3(0.0), end = vec3(0.0);
  if (traced) {
    ShadowSegment s = segments[i];
    vec3 p = vec3(s.origin[0], s.origin[1], s.origin[2]);
    vec3 q = vec3(s.end[0], s.end[1], s.end[2]);
    vec3 np = vec3(s.origin_normal[0], s.origin_normal[1], s.origin_normal[2]);
    vec3 nq = vec3(s.end_normal[0], s.end_normal[1], s.end_normal[2]);
    org = OffsetSegmentEnd(p, np, q);
    end = OffsetSegmentEnd(q, nq, p);
  }
  uint r = OccludedInChunk4Subgroup(traced, org, end - org, 0.0, 1.0 - params.end_epsilon, params.node_count,
                                    params.node_base, params.ref_base, params.triangle_base);
  if (traced && r != 0u) occlusion[i] = r;
#ifdef OOC_BVH_SIMD_COUNTERS
  uint with_ray = subgroupBallotBitCount(subgroupBallot(traced));
  if (subgroupElect()) {
    atomicAdd(simd_counters[0], 1u);
    atomicAdd(simd_counters[1], with_ray);
  }
#endif
#else
#ifdef OOC_BVH_SIMD_COUNTERS
  uint with_ray = subgroupBallotBitCount(subgroupBallot(i < params.segment_count && occlusion[i] == 0u));
  if (subgroupElect()) {
    atomicAdd(simd_counters[0], 1u);
    atomicAdd(simd_counters[1], with_ray);
  }
#endif
  if (i >= params.segment_count) return;
  if (occlusion[i] != 0u) return;
  ShadowSegment s = segments[i];
  vec3 p = vec3(s.origin[0], s.origin[1], s.origin[2]);
  vec3 q = vec3(s.end[0], s.end[1], s.end[2]);
  vec3 np = vec3(s.origin_normal[0], s.origin_normal[1], s.origin_normal[2]);
  vec3 nq = vec3(s.end_normal[0], s.end_normal[1], s.end_normal[2]);
  vec3 org = OffsetSegmentEnd(p, np, q);
  vec3 end = OffsetSegmentEnd(q, nq, p);
#ifdef OOC_VISIBILITY_BVH4
  uint r = OccludedInChunk4(org, end - org, 0.0, 1.0 - params.end_epsilon, params.node_count, params.node_base,
                            params.ref_base, params.triangle_base);
#else
  uint r = OccludedInChunk(org, end - org, 0.0, 1.0 - params.end_epsilon, params.node_count, params.node_base,
                           params.ref_base, params.triangle_base);
#endif
  if (r != 0u) occlusion[i] = r;
#endif
#ifdef OOC_BVH_SIMD_COUNTERS
  atomicAdd(simd_counters[2], simd_node_turns);
  atomicAdd(simd_counters[3], simd_node_lanes);
  atomicAdd(simd_counters[4], simd_leaf_turns);
  atomicAdd(simd_counters[5], simd_leaf_lanes);
  atomicAdd(simd_counters[6], bvh_nodes_visited);
  atomicAdd(simd_counters[7], bvh_triangles_tested);
#endif
}
