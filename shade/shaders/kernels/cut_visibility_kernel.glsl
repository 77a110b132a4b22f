// VISIBILITYTEST (Algorithm 3 line 12 of the paper) for the lightcuts of one submatrix against one mesh
// block: one invocation per (sample, cut entry), neighbouring samples' same entries together. The shadow segment runs from the sample to the
// entry's representative VPL (offset off both surfaces, bvh_traverse.glsl) and is tested against
// every geometry chunk of the block (a box test, then the chunk's SBVH). An occluded entry gets
// kCutOccludedBit in its cut word and is skipped from then on, so visiting every vertex
// (submatrix, mesh block) of a submatrix in turn leaves the AND of visibility over all its mesh
// blocks. Each entry belongs to one invocation; with one invocation per entry only narrow
// entries, two to a word, need an atomic mark; the per-sample loop (kSampleLoop) owns all of
// its sample's words and needs none.
#define OOC_LB_CACHED_HEADER
#include "shading_common.glsl"

#define OOC_BVH_NODES_BINDING 5
#define OOC_BVH_REFS_BINDING 6
#define OOC_BVH_TRIANGLES_BINDING 7
#define OOC_BVH_TEXEL_BUFFERS 1
#include "visibility_layout.glsl"
#include "bvh_traverse.glsl"

// The mesh block's chunk records (MeshChunkRecord, 3 RGBA32UI texels each: the bases, then the
// bounds' lo and hi), a texel buffer like the chunks' arrays; the bases are read only for a
// chunk whose box the segment crosses.
layout(set = 0, binding = 8) uniform usamplerBuffer chunk_texels;

layout(local_size_x = kShadingLocalSize) in;

// One invocation per sample looping over its cut entries (true), or one per (sample, entry)
// (false): a pipeline specialization the host picks by the device (ShadingSetup). On a CPU
// device the loop sets the receiver up once per sample instead of once per entry, and its SIMD
// lanes are neighbouring samples at the same entry, as in the runs below; a GPU wants the many
// short invocations.
layout(constant_id = 0) const bool kSampleLoop = false;
// The per-sample loop's list of the entries it traces, sized for the largest cut a pass keeps
// (the host sets it as for SAMPLELIGHTCUTS' arrays).
layout(constant_id = 1) const uint kCutArraySize = 64u;

// What the invocation did, for the work counters (added once at its end).
uint tests = 0u, traversals = 0u;

// The entry's word. In the per-sample loop the invocation owns its sample's entries, their
// words (narrow entries pair within a sample: the capacity is even) and their occlusion bits,
// so plain reads and writes suffice; lavapipe turns each atomic into a loop over the SIMD lanes
// with a fence per lane. One invocation per entry shares words with its neighbours: atomics.
uint EntryWordForTest(uint slot) { return kSampleLoop ? CutWord(slot) : CutWordAtomic(slot); }

void MarkEntryOccluded(uint slot, uint word) {
  if (!kSampleLoop) {
    MarkCutOccluded(slot, word);
  } else if (RecomputedCut()) {
    cut_bits[CutBitWord(slot)] |= CutBitMask(slot);
  } else if (!NarrowCut()) {
    cut_refs[slot] = word | kCutOccludedBit;
  } else {
    cut_refs[slot >> 1] |= kNarrowOccluded << ((slot & 1u) * 16u);
  }
}

// VISIBILITYTEST of cut entry `slot`, holding `ref` (not occluded yet), against the mesh block.
// The representative's position and normal are read once per entry.
void TestEntry(Receiver r, uint slot, uint ref) {
  uint leaf = RepresentativeLeaf(ref);
  vec3 ny = LeafNormal(leaf);
  vec3 y;
  float unclamped;
  vec3 f = VplUnitContribution(r, LeafPosition(leaf), ny, params.min_distance2, y, unclamped);
  if (f == vec3(0.0)) return;  // contributes nothing: no ray needed
  // Only cosine emitters sit on a surface; point, spot and directional ends get no offset.
  vec3 end_normal = (ny.x >= 2.0 || ny.x <= -2.0 || dot(ny, ny) < 0.25) ? vec3(0.0) : ny;
  vec3 org = OffsetSegmentEnd(r.p, r.n, y);
  vec3 end = OffsetSegmentEnd(y, end_normal, r.p);
  vec3 dir = end - org;
  float tmax = 1.0 - params.end_epsilon;
  vec3 inv_dir = SafeReciprocal(dir);
  ++tests;
  for (uint c = 0u; c < params.chunk_count; ++c) {
    vec3 lo = uintBitsToFloat(texelFetch(chunk_texels, int(3u * c + 1u)).xyz);
    vec3 hi = uintBitsToFloat(texelFetch(chunk_texels, int(3u * c + 2u)).xyz);
    float tnear;
    if (!IntersectBox(org, inv_dir, 0.0, tmax, lo, hi, tnear)) continue;
    ++traversals;
    uvec4 ch = texelFetch(chunk_texels, int(3u * c));  // node_count, node_base, ref_base, triangle_base
    // The chunk's BVH as the host prepared it (kBvhWidth, visibility_layout.glsl).
    uint o = kBvhWidth == 4u ? OccludedInChunk4(org, dir, 0.0, tmax, ch.x, ch.y, ch.z, ch.w)
                             : OccludedInChunk(org, dir, 0.0, tmax, ch.x, ch.y, ch.z, ch.w);
    if (o != 0u) {
      MarkEntryOccluded(slot, ref);
      return;
    }
  }
}

void main() {
  LbCacheHeader();  // the light block header's words once (lights.glsl)
  if (kSampleLoop) {
    uint i = LocalIndex();
    if (i >= params.sample_count) return;
    Receiver r = MakeReceiver(params.sample_first + i);
    // First the entries that need a ray (not occluded yet, contributing), listed; then the
    // segments of the listed ones. lavapipe runs a loop body's every branch masked at every
    // turn, so testing in the first loop ran the segment and traversal code at every entry of
    // the longest cut of the SIMD group, about half of which need no ray; the list makes that
    // code run as many turns as the group's largest count of rays.
    uint todo[kCutArraySize];
    uint n = 0u;
    for (uint e = 0u; e < params.max_cut; ++e) {
      uint ref = EntryWordForTest(i * params.max_cut + e);
      if (ref == kNoLight) break;  // a cut's entries come first, then only kNoLight
      if ((ref & kCutOccludedBit) != 0u) continue;
      uint leaf = RepresentativeLeaf(ref);
      vec3 y;
      float unclamped;
      vec3 f = VplUnitContribution(r, LeafPosition(leaf), LeafNormal(leaf), params.min_distance2, y,
                                   unclamped);
      if (f != vec3(0.0)) todo[n++] = e;
    }
    for (uint k = 0u; k < n; ++k) {
      uint slot = i * params.max_cut + todo[k];
      TestEntry(r, slot, EntryWordForTest(slot));
    }
  } else {
    // Invocation t -> (sample i, cut entry e) in runs of kCoherentSamples samples per entry
    // (shading_layout.glsl); the host dispatches the samples rounded up to whole runs.
    uint t = LocalIndex();
    uint run = t / (kCoherentSamples * params.max_cut);
    uint within = t - run * (kCoherentSamples * params.max_cut);
    uint e = within / kCoherentSamples;
    uint i = run * kCoherentSamples + (within - e * kCoherentSamples);
    if (i >= params.sample_count) return;
    uint slot = i * params.max_cut + e;
    uint ref = EntryWordForTest(slot);
    if (ref == kNoLight || (ref & kCutOccludedBit) != 0u) return;
    TestEntry(MakeReceiver(params.sample_first + i), slot, ref);
  }
  CountWork(kWorkVisibilityTests, tests);
  CountWork(kWorkChunkTraversals, traversals);
  CountWork(kWorkBvhNodes, bvh_nodes_visited);
  CountWork(kWorkTriangles, bvh_triangles_tested);
}
