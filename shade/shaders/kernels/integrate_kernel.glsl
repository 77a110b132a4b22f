// INTEGRATE (Algorithm 3 line 13 of the paper): once the submatrix's last vertex is done, each sample
// adds the estimates of its unoccluded cut entries, [Walter 2005]'s cluster estimate
// E_cluster · f_r · G(representative), with the geometry term bounded (lights.glsl: d² clamped
// from below to min_distance2). The luminance the bound removed is accumulated for the stats.
// The direct AOV: an entry whose representative VPL has bounce 0 (light tree leaf_bounce) adds
// its estimate to `direct` too. A cluster may mix bounces; attributing it by its
// power-proportionally chosen representative keeps the split unbiased, as the cluster estimate
// itself is; with --exact every entry is a leaf and the split is exact.
// With kShadingErrorBound it also bounds how far the sample's luminance can be from the one
// --exact gives with the same VPLs: a cluster's exact luminance lies in [0, B], B its upper bound
// with visibility 1 (ClusterUnitBound · E, which bounds every VPL in it, the representative too),
// so it differs from the estimate c (0 if occluded) by at most max(c, B - c); leaves add nothing.
//
// A cluster's estimate is stratified over its two children (ClusterEstimate): the unoccluded
// part is each child's energy at that child's representative, and the visibility is the one
// VISIBILITYTEST found for the cluster's representative (the first child's), a ratio estimator
// of the kind of [Heitz et al. 2018]: the shadow ray is the cost, the representatives' shading
// is cheap. Where the second child's representative adds nothing (it faces away, or is behind
// the receiver) the estimate is Walter's, E · f(representative): that keeps it unbiased over the
// representatives' draw where a child is dark, and what is left is the ratio's own bias where
// the children are lit and their visibility differs. Measured (docs/accuracy.md): relMSE 6-33 %
// lower than Walter's at the same cut and the same rays, the most at coarse cuts and few VPLs.
#define OOC_LB_CACHED_HEADER
#include "shading_common.glsl"

layout(local_size_x = kShadingLocalSize) in;
// Whether the render bounds the error (kShadingErrorBound): a specialization the host sets, so
// the bound's code (ClusterUnitBound: the box and cone reads, square roots) is compiled out when
// off; lavapipe would otherwise run it masked at every entry (shading_common.glsl).
layout(constant_id = 4) const bool kErrorBoundKernel = true;

// What cut entry `ref` adds at r, visible, whose representative `leaf` gives f (not 0; its
// unclamped factor `unclamped`): Walter's E · f for a leaf, the two children's stratified sum
// for a cluster (above). Also what the geometry term's bound removed from it (luminance), and
// the part of it whose representatives are direct light (bounce 0; with `split`).
vec3 ClusterEstimate(Receiver r, uint ref, uint leaf, vec3 f, float unclamped, bool split, out float removed,
                     out vec3 direct) {
  vec3 e = RefEnergy(ref);
  vec3 c = f * e;
  removed = Luminance(c) * (unclamped - 1.0);
  direct = split && LeafBounce(leaf) == 0u ? c : vec3(0.0);
  if ((ref & kLightLeafBit) != 0u) return c;
  uint child = NodeChild(ref, 1u);
  uint leaf1 = RepresentativeLeaf(child);
  vec3 y1;
  float unclamped1;
  vec3 f1 = LeafUnitContribution(r, leaf1, params.min_distance2, y1, unclamped1);
  if (f1 == vec3(0.0)) return c;
  // The first child's energy as the node's less the second's (the node's is their sum).
  vec3 e1 = min(RefEnergy(child), e);
  vec3 c0 = f * (e - e1), c1 = f1 * e1;
  removed = Luminance(c0) * (unclamped - 1.0) + Luminance(c1) * (unclamped1 - 1.0);
  direct = split ? (LeafBounce(leaf) == 0u ? c0 : vec3(0.0)) + (LeafBounce(leaf1) == 0u ? c1 : vec3(0.0)) : vec3(0.0);
  return c0 + c1;
}

void main() {
  uint i = LocalIndex();
  if (i >= params.sample_count) return;
  uint s = params.sample_first + i;
  Receiver r = MakeReceiver(s);
  LbCacheHeader();  // the light block header's words once (lights.glsl)
  uint base = i * params.max_cut;
  vec3 sum = vec3(0.0), direct = vec3(0.0);
  bool split = LbHasLeafBounce();
  float removed = 0.0, bound = 0.0;
  bool want_bound = kErrorBoundKernel && (params.flags & kShadingErrorBound) != 0u;
  uint size = 0u, rays = 0u;
  for (uint k = 0u; k < params.max_cut; ++k) {
    uint word = CutWord(base + k);
    if (word == kNoLight) break;
    uint ref = word & ~kCutOccludedBit;
    ++size;
    vec3 y;
    float unclamped;
    uint leaf = RepresentativeLeaf(ref);
    vec3 f = VplUnitContribution(r, LeafPosition(leaf), LeafNormal(leaf), params.min_distance2, y,
                                 unclamped);
    bool occluded = (word & kCutOccludedBit) != 0u;
    vec3 c = vec3(0.0);
    if (f != vec3(0.0) && !occluded) {
      float cut_removed;
      vec3 cut_direct;
      c = ClusterEstimate(r, ref, leaf, f, unclamped, split, cut_removed, cut_direct);
      sum += c;
      direct += cut_direct;
      removed += cut_removed;
    }
    if (want_bound && (ref & kLightLeafBit) == 0u) {
      float b = Luminance(ClusterUnitBound(r, ref, params.min_distance2) * RefEnergy(ref));
      float l = Luminance(c);
      bound += max(l, b - l);
    }
    if (f != vec3(0.0)) ++rays;
  }
  SampleAccum a = accum[s];
  a.radiance[0] += sum.x;
  a.radiance[1] += sum.y;
  a.radiance[2] += sum.z;
  a.clamped_luminance += removed;
  a.cut_size_sum += float(size);
  a.cuts += 1.0;
  a.shadow_rays += float(rays);
  a.direct[0] += direct.x;
  a.direct[1] += direct.y;
  a.direct[2] += direct.z;
  if (split) a.split_cuts += 1.0;
  a.error_bound += bound;
  accum[s] = a;
}
