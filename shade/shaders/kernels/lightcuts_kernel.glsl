// SAMPLELIGHTCUTS (Algorithm 3 line 11 of the paper): a lightcut [Walter et al. 2005] per surface sample
// over the submatrix's light subtree. The cut starts at the subtree's root and repeatedly
// replaces a node by its two children until every node's error bound (its upper bound with
// visibility 1) is below params.error times the estimate of the rest of the cut, or the cut holds
// params.max_cut nodes (a capped cut, counted with the bound it was left with). The rest, not the
// whole estimate: a node whose representative overestimates it (one close to the receiver)
// would otherwise raise the total that ends its own refinement, and at a coarse --error such
// nodes stayed in the cut as blocks of light too bright. The node refined next is the one that
// misses that criterion by the most, the largest bound + error * estimate (bound > error * (total
// - estimate) is bound + error * estimate > error * total), not the largest bound: the largest
// bound alone could meet its criterion while a node with a smaller bound but a larger estimate
// missed its own, and the cut ended with that node, and its overestimate, unrefined (measured:
// 5-25 % less error against --exact for 2-4 % more shadow rays, docs/accuracy.md). With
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
    // key = bound + error * estimate: what the refinement order and the criterion compare, kept
    // instead of the bound so that the scan reads one array. A leaf, whose bound is 0, meets its
    // criterion by definition: its key is kLeafKey, so that no rounding of the running total
    // can make it the node to refine.
    float key[kCutArraySize];
    const float kLeafKey = -3.0e38;
    float estimate[kCutArraySize];
    float scale[kCutArraySize];
    refs[0] = params.root;
    n = 1u;
    vec3 lp, wi;
    float unclamped;
    vec3 e0 = RefEnergy(params.root);
    scale[0] = LeafUnitScale(r, RepresentativeLeaf(params.root), params.min_distance2, lp, unclamped, wi);
    estimate[0] = scale[0] == 0.0 ? 0.0 : Luminance((diffuse ? brdf : EvalBrdf(r, wi)) * scale[0] * e0);
    key[0] = (params.root & kLightLeafBit) != 0u
                 ? kLeafKey
                 : Luminance(ClusterUnitBound(r, params.root, params.min_distance2) * e0) + params.error * estimate[0];
    float total = estimate[0];
    while (n < params.max_cut) {
      // The largest bound + error * estimate (the first of equal ones), kept in a register
      // while scanning: no load at the lanes' diverging index per step.
      uint worst = 0u;
      float worst_key = key[0];
      for (uint k = 1u; k < n; ++k) {
        float kk = key[k];
        if (kk > worst_key) {
          worst = k;
          worst_key = kk;
        }
      }
      if (worst_key <= params.error * total) break;
      uint node = refs[worst];  // key > kLeafKey: an internal node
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
        // The estimate from a register, not read back from the array at the lanes' own slots.
        float est = sc == 0.0 ? 0.0 : Luminance((diffuse ? brdf : EvalBrdf(r, wi)) * sc * e);
        estimate[slot] = est;
        key[slot] = (child & kLightLeafBit) != 0u
                        ? kLeafKey
                        : Luminance(ClusterUnitBound(r, child, params.min_distance2) * e) + params.error * est;
        total += est;
      }
      ++n;
    }
    // The sample's entries, then kNoLight to the capacity; narrow entries two to a word, each
    // word written once (the capacity is even, so the sample's words are its own).
    if (NarrowCut()) {
      for (uint k = 0u; k < params.max_cut; k += 2u) {
        uint lo = k < n ? NarrowEntry(refs[k]) : kNarrowNone;
        uint hi = k + 1u < n ? NarrowEntry(refs[k + 1u]) : kNarrowNone;
        cut_refs[(base + k) >> 1] = lo | (hi << 16);
      }
    } else {
      for (uint k = 0u; k < params.max_cut; ++k) cut_refs[base + k] = k < n ? refs[k] : kNoLight;
    }
    CountWork(kWorkCutRefinements, n - 1u);
    // A cut that reached the capacity with a node still above the criterion: the cap, not
    // --error, ended it; its error bound is the largest bound of such a node relative to the
    // cut's estimate.
    if (n == params.max_cut) {
      bool capped = false;
      float worst_bound = 0.0;
      for (uint k = 0u; k < n; ++k)
        if (key[k] > params.error * total) {
          capped = true;
          worst_bound = max(worst_bound, key[k] - params.error * estimate[k]);
        }
      if (capped) {
        CountWork(kWorkCappedCuts, 1u);
        float relative = total > 0.0 ? min(worst_bound / total, 3.0e38) : 3.0e38;
        atomicMax(work_counters[2u * kWorkMaxCappedBound], floatBitsToUint(relative));
      }
    }
    return;
  }
  for (uint k = n; k < params.max_cut; ++k) StoreCutEntry(base + k, kNoLight);
}
