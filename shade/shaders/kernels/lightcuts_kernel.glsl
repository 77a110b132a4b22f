// SAMPLELIGHTCUTS (Algorithm 3 line 11 of the paper): a lightcut [Walter et al. 2005] per surface sample
// over the submatrix's light subtree. The cut starts at the subtree's root and repeatedly
// replaces the node with the largest error bound (its upper bound with visibility 1) by its two
// children, until every node's bound is below params.error times the estimate of the rest of the
// cut, or the cut holds params.max_cut nodes (a capped cut, counted with the bound it was left
// with). The rest, not the whole estimate: a node whose representative overestimates it (one
// close to the receiver) would otherwise raise the total that ends its own refinement, and at a
// coarse --error such nodes stayed in the cut as blocks of light too bright. With
// kShadingExact the cut is a run of leaves instead (--exact, processed in passes of max_cut
// leaves). Writes the cut's references, none occluded yet; visibility and integration follow in
// the other kernels. params.max_cut is this pass's capacity: the light block's leaf count where
// that is below the view's max cut size, since a cut never holds more nodes than its tree has
// leaves. With kShadingCutBits it runs at every vertex of the submatrix, into the shared scratch,
// and clears the flags at the first.
#define OOC_LB_CACHED_HEADER
#include "shading_common.glsl"

layout(local_size_x = kShadingLocalSize) in;
// The cut's working arrays hold the view's max cut size (<= kMaxCutCapacity): a specialization,
// so the default 64 costs a GPU no more private memory than before.
layout(constant_id = 1) const uint kCutArraySize = 64u;
// Whether every reader of the cut stops at its first kNoLight (VISIBILITYTEST's per-sample loop
// and INTEGRATE; the host sets it with kSampleLoop): then only the entries up to that terminator
// are written, not kNoLight to the capacity. At a capacity of 256 and cuts of ~46 entries the
// padding was 80 % of the cut state's writes (SAMPLELIGHTCUTS 15 % of its time on lavapipe). The
// per-entry VISIBILITYTEST reads every slot, so it needs the padding.
layout(constant_id = 0) const bool kTerminatedCuts = false;

void main() {
  uint i = LocalIndex();
  if (i >= params.sample_count) return;
  uint base = i * params.max_cut;
  ClearCutBits(i);
  uint n = 0u;
  if ((params.flags & kShadingExact) != 0u) {
    for (; n < params.exact_count; ++n) StoreCutEntry(base + n, kLightLeafBit | (params.exact_first + n));
  } else {
    LbCacheHeader();
    Receiver r = MakeReceiver(params.sample_first + i);
    // At a diffuse receiver the BRDF is one constant, so a node's estimate is
    // Luminance(brdf * scale * energy) with its representative's scale (LeafUnitScale), and the
    // first child, whose representative is its parent's (prep orders the children so), reuses
    // the parent's scale instead of evaluating it again: the same floats, half the evaluations.
    bool diffuse = r.exponent == 0.0;
    vec3 brdf = BrdfUpperBound(r);  // == EvalBrdf(r, any wi) when diffuse
    uint refs[kCutArraySize];
    float bound[kCutArraySize];
    float estimate[kCutArraySize];
    float scale[kCutArraySize];
    refs[0] = params.root;
    n = 1u;
    vec3 lp, wi;
    float unclamped;
    vec3 e0 = RefEnergy(params.root);
    scale[0] = LeafUnitScale(r, RepresentativeLeaf(params.root), params.min_distance2, lp, unclamped, wi);
    estimate[0] = scale[0] == 0.0 ? 0.0 : Luminance((diffuse ? brdf : EvalBrdf(r, wi)) * scale[0] * e0);
    bound[0] = (params.root & kLightLeafBit) != 0u ? 0.0 : Luminance(ClusterUnitBound(r, params.root, params.min_distance2) * e0);
    float total = estimate[0];
    while (n < params.max_cut) {
      // The largest bound (the first of equal ones), kept in a register while scanning: no
      // load at the lanes' diverging index per step.
      uint worst = 0u;
      float worst_bound = bound[0];
      for (uint k = 1u; k < n; ++k) {
        float b = bound[k];
        if (b > worst_bound) {
          worst = k;
          worst_bound = b;
        }
      }
      if (worst_bound <= params.error * (total - estimate[worst])) break;
      uint node = refs[worst];  // bound > 0: an internal node
      total -= estimate[worst];
      uint parent_rep = NodeRepresentative(node);
      float parent_scale = scale[worst];
      for (uint c = 0u; c < 2u; ++c) {
        uint child = NodeChild(node, c);
        uint slot = c == 0u ? worst : n;
        vec3 e = RefEnergy(child);
        uint leaf = RepresentativeLeaf(child);
        float sc = parent_scale;
        if (!diffuse || leaf != parent_rep) sc = LeafUnitScale(r, leaf, params.min_distance2, lp, unclamped, wi);
        refs[slot] = child;
        scale[slot] = sc;
        estimate[slot] = sc == 0.0 ? 0.0 : Luminance((diffuse ? brdf : EvalBrdf(r, wi)) * sc * e);
        bound[slot] = (child & kLightLeafBit) != 0u ? 0.0 : Luminance(ClusterUnitBound(r, child, params.min_distance2) * e);
        total += estimate[slot];
      }
      ++n;
    }
    // The sample's entries, then kNoLight to the capacity (or only as the terminator, with
    // kTerminatedCuts); narrow entries two to a word, each word written once (the capacity is
    // even, so the sample's words are its own).
    uint end = kTerminatedCuts ? min(n + 1u, params.max_cut) : params.max_cut;
    if (NarrowCut()) {
      for (uint k = 0u; k < end; k += 2u) {
        uint lo = k < n ? NarrowEntry(refs[k]) : kNarrowNone;
        uint hi = k + 1u < n ? NarrowEntry(refs[k + 1u]) : kNarrowNone;
        cut_refs[(base + k) >> 1] = lo | (hi << 16);
      }
    } else {
      for (uint k = 0u; k < end; ++k) cut_refs[base + k] = k < n ? refs[k] : kNoLight;
    }
    CountWork(kWorkCutRefinements, n - 1u);
    // A cut that reached the capacity with a node still above the criterion: the cap, not
    // --error, ended it; its error bound is that node's relative to the cut's estimate.
    if (n == params.max_cut) {
      uint worst = 0u;
      for (uint k = 1u; k < n; ++k)
        if (bound[k] > bound[worst]) worst = k;
      float worst_bound = bound[worst];
      if (worst_bound > params.error * (total - estimate[worst])) {
        CountWork(kWorkCappedCuts, 1u);
        float relative = total > 0.0 ? min(worst_bound / total, 3.0e38) : 3.0e38;
        atomicMax(work_counters[2u * kWorkMaxCappedBound], floatBitsToUint(relative));
      }
    }
    return;
  }
  uint end = kTerminatedCuts ? min(n + 1u, params.max_cut) : params.max_cut;
  for (uint k = n; k < end; ++k) StoreCutEntry(base + k, kNoLight);
}
