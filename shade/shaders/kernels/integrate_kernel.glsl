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
#define OOC_LB_CACHED_HEADER
#include "shading_common.glsl"

layout(local_size_x = kShadingLocalSize) in;
// Whether the render bounds the error (kShadingErrorBound): a specialization the host sets, so
// the bound's code (ClusterUnitBound: acos, asin, the box and cone reads) is compiled out when
// off; lavapipe would otherwise run it masked at every entry (shading_common.glsl).
layout(constant_id = 4) const bool kErrorBoundKernel = true;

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
    if (want_bound && (ref & kLightLeafBit) == 0u) {
      vec3 e = RefEnergy(ref);
      float b = Luminance(ClusterUnitBound(r, ref, params.min_distance2) * e);
      float c = f != vec3(0.0) && !occluded ? Luminance(f * e) : 0.0;
      bound += max(c, b - c);
    }
    if (f == vec3(0.0)) continue;
    ++rays;
    if (occluded) continue;
    vec3 c = f * RefEnergy(ref);
    sum += c;
    if (split && LeafBounce(leaf) == 0u) direct += c;
    removed += Luminance(c) * (unclamped - 1.0);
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
