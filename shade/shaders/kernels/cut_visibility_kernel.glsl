// VISIBILITYTEST (Algorithm 3 line 12 of the paper) for the lightcuts of one submatrix against one mesh
// block: one invocation per (sample, cut entry), neighbouring samples' same entries together. The shadow segment runs from the sample to the
// entry's representative VPL (offset off both surfaces, bvh_traverse.glsl) and is tested against
// every geometry chunk of the block (a box test, then the chunk's SBVH). An occluded entry gets
// kCutOccludedBit in its cut word and is skipped from then on, so visiting every vertex
// (submatrix, mesh block) of a submatrix in turn leaves the AND of visibility over all its mesh
// blocks. Each entry belongs to one invocation; only narrow entries, two to a word,
// need an atomic mark.
#include "shading_common.glsl"

#define OOC_BVH_NODES_BINDING 5
#define OOC_BVH_REFS_BINDING 6
#define OOC_BVH_TRIANGLES_BINDING 7
#define OOC_BVH_TEXEL_BUFFERS 1
#include "visibility_layout.glsl"
#include "bvh_traverse.glsl"

layout(std430, set = 0, binding = 8) readonly buffer Chunks { MeshChunkRecord chunks[]; };

layout(local_size_x = kShadingLocalSize) in;

void main() {
  // Invocation t -> (sample i, cut entry e) in runs of kCoherentSamples samples per entry
  // (shading_layout.glsl); the host dispatches the samples rounded up to whole runs.
  uint t = LocalIndex();
  uint run = t / (kCoherentSamples * params.max_cut);
  uint within = t - run * (kCoherentSamples * params.max_cut);
  uint e = within / kCoherentSamples;
  uint i = run * kCoherentSamples + (within - e * kCoherentSamples);
  if (i >= params.sample_count) return;
  uint slot = i * params.max_cut + e;
  uint ref = CutWordAtomic(slot);
  if (ref == kNoLight || (ref & kCutOccludedBit) != 0u) return;
  Receiver r = MakeReceiver(params.sample_first + i);
  uint leaf = RepresentativeLeaf(ref);
  vec3 y;
  float unclamped;
  vec3 f = LeafUnitContribution(r, leaf, params.min_distance2, y, unclamped);
  if (f == vec3(0.0)) return;  // contributes nothing: no ray needed
  vec3 ny = LeafNormal(leaf);
  // Only cosine emitters sit on a surface; point, spot and directional ends get no offset.
  vec3 end_normal = (ny.x >= 2.0 || ny.x <= -2.0 || dot(ny, ny) < 0.25) ? vec3(0.0) : ny;
  vec3 org = OffsetSegmentEnd(r.p, r.n, y);
  vec3 end = OffsetSegmentEnd(y, end_normal, r.p);
  vec3 dir = end - org;
  float tmax = 1.0 - params.end_epsilon;
  vec3 inv_dir = SafeReciprocal(dir);
  uint traversals = 0u;
  for (uint c = 0u; c < params.chunk_count; ++c) {
    MeshChunkRecord ch = chunks[c];
    float tnear;
    if (!IntersectBox(org, inv_dir, 0.0, tmax, vec3(ch.lo[0], ch.lo[1], ch.lo[2]), vec3(ch.hi[0], ch.hi[1], ch.hi[2]), tnear))
      continue;
    ++traversals;
    uint o = OccludedInChunk(org, dir, 0.0, tmax, ch.node_count, ch.node_base, ch.ref_base, ch.triangle_base);
    if (o != 0u) {
      MarkCutOccluded(slot, ref);
      break;
    }
  }
  CountWork(kWorkVisibilityTests, 1u);
  CountWork(kWorkChunkTraversals, traversals);
  CountWork(kWorkBvhNodes, bvh_nodes_visited);
  CountWork(kWorkTriangles, bvh_triangles_tested);
}
