// Shadow-ray traversal of one geometry chunk's BVH2 or BVH4 (VISIBILITYTEST, Algorithm 3 line 12
// of the paper), watertight and self-intersection-safe.
//
// Include after "ooc/format/layout.h" and "visibility_layout.glsl". This file declares the
// chunk's three storage buffers itself; define OOC_BVH_SET / OOC_BVH_NODES_BINDING /
// OOC_BVH_REFS_BINDING / OOC_BVH_TRIANGLES_BINDING first to move them (defaults: set 0,
// bindings 0, 1, 2), and OOC_BVH_TEXEL_BUFFERS to bind them as texel buffers. Compile with OOC_WATERTIGHT_FLOAT64 defined (needs shaderFloat64) for
// the double-precision fallback of the triangle test.
//
// Pieces:
//  - OffsetRayOrigin: Wächter & Binder, "A Fast and Robust Method for Avoiding
//    Self-Intersection", Ray Tracing Gems (2019) ch. 6.
//  - IntersectTriangleWatertight: Woop, Benthin & Wald, "Watertight Ray/Triangle
//    Intersection", JCGT 2(1) 2013 — shear + permutation, so shared edges and vertices are
//    tested with bit-identical edge functions. Edge functions that are exactly 0 count as
//    inside (conservative: a ray through an edge or vertex hits at least one triangle; a
//    shadow ray only needs any hit). With OOC_WATERTIGHT_FLOAT64, a zero edge function is
//    recomputed in double (exact for float inputs: 24x24-bit products fit in 53 bits), as
//    Woop et al. do, so only true edge hits are inside.
//  - IntersectBox: slab test made conservative in the manner of Ize, "Robust BVH Ray
//    Traversal", JCGT 2(2) 2013: the slab interval is widened by 2*gamma(7) relative (the
//    reciprocal is allowed 2.5 ulp in Vulkan, so 7 roundings instead of Ize's 3).
//  - OccludedInChunk: stack-based traversal, both child boxes in the parent, nearer child
//    first, a local array stack (measured faster on lavapipe than a shared-memory stack).
//  - OccludedInChunk4 (texel buffers only): the same over the chunk's 4-wide BVH (Bvh4Node,
//    collapsed on the host), the four child boxes tested as vec4 slabs; what the shading
//    kernels run with kBvhWidth 4 (docs/bench-shade.md has the measurements).
//  - OccludedInChunk4Subgroup (OOC_BVH_SUBGROUP): the same traversal by a whole 8-lane
//    subgroup, one ray (or two) at a time with the lanes on the node's slots; same answers,
//    measured slower on lavapipe (0.35-0.88x), so only bench/shadow_ray_bench and the tests run it.
#ifndef OOC_SHADE_BVH_TRAVERSE_GLSL
#define OOC_SHADE_BVH_TRAVERSE_GLSL

#ifndef OOC_BVH_SET
#define OOC_BVH_SET 0
#endif
#ifndef OOC_BVH_NODES_BINDING
#define OOC_BVH_NODES_BINDING 0
#endif
#ifndef OOC_BVH_REFS_BINDING
#define OOC_BVH_REFS_BINDING 1
#endif
#ifndef OOC_BVH_TRIANGLES_BINDING
#define OOC_BVH_TRIANGLES_BINDING 2
#endif

// The chunk's arrays, as storage buffers or, with OOC_BVH_TEXEL_BUFFERS defined, as uniform
// texel buffers (nodes RGBA32UI, 4 texels each; refs R32UI; triangles RGBA32F, 3 texels each):
// lavapipe serves texelFetch 4-5x faster than storage-buffer loads, and a GPU reads them
// through its texture cache. The accessors below hide which.
#ifdef OOC_BVH_TEXEL_BUFFERS
layout(set = OOC_BVH_SET, binding = OOC_BVH_NODES_BINDING) uniform usamplerBuffer bvh_node_texels;
layout(set = OOC_BVH_SET, binding = OOC_BVH_REFS_BINDING) uniform usamplerBuffer bvh_ref_texels;
layout(set = OOC_BVH_SET, binding = OOC_BVH_TRIANGLES_BINDING) uniform samplerBuffer bvh_triangle_texels;

uint BvhNodeCount() { return uint(textureSize(bvh_node_texels)) / 4u; }
uint BvhRefCount() { return uint(textureSize(bvh_ref_texels)); }
uint BvhTriangleCount() { return uint(textureSize(bvh_triangle_texels)) / 3u; }
BvhNode BvhNodeAt(uint i) {
  uvec4 a = texelFetch(bvh_node_texels, int(4u * i));
  uvec4 b = texelFetch(bvh_node_texels, int(4u * i + 1u));
  uvec4 c = texelFetch(bvh_node_texels, int(4u * i + 2u));
  uvec4 d = texelFetch(bvh_node_texels, int(4u * i + 3u));
  BvhNode n;
  n.lo0 = float[3](uintBitsToFloat(a.x), uintBitsToFloat(a.y), uintBitsToFloat(a.z));
  n.hi0 = float[3](uintBitsToFloat(a.w), uintBitsToFloat(b.x), uintBitsToFloat(b.y));
  n.lo1 = float[3](uintBitsToFloat(b.z), uintBitsToFloat(b.w), uintBitsToFloat(c.x));
  n.hi1 = float[3](uintBitsToFloat(c.y), uintBitsToFloat(c.z), uintBitsToFloat(c.w));
  n.child = uint[2](d.x, d.y);
  n.count = uint[2](d.z, d.w);
  return n;
}
uint BvhRefAt(uint i) { return texelFetch(bvh_ref_texels, int(i)).x; }
void BvhTriangleAt(uint i, out vec3 v0, out vec3 v1, out vec3 v2) {
  v0 = texelFetch(bvh_triangle_texels, int(3u * i)).xyz;
  v1 = texelFetch(bvh_triangle_texels, int(3u * i + 1u)).xyz;
  v2 = texelFetch(bvh_triangle_texels, int(3u * i + 2u)).xyz;
}
#else
layout(std430, set = OOC_BVH_SET, binding = OOC_BVH_NODES_BINDING) readonly buffer BvhNodes {
  BvhNode bvh_nodes[];
};
layout(std430, set = OOC_BVH_SET, binding = OOC_BVH_REFS_BINDING) readonly buffer BvhRefs {
  uint bvh_refs[];
};
layout(std430, set = OOC_BVH_SET, binding = OOC_BVH_TRIANGLES_BINDING) readonly buffer BvhTriangles {
  Triangle bvh_triangles[];
};

uint BvhNodeCount() { return uint(bvh_nodes.length()); }
uint BvhRefCount() { return uint(bvh_refs.length()); }
uint BvhTriangleCount() { return uint(bvh_triangles.length()); }
BvhNode BvhNodeAt(uint i) { return bvh_nodes[i]; }
uint BvhRefAt(uint i) { return bvh_refs[i]; }
void BvhTriangleAt(uint i, out vec3 v0, out vec3 v1, out vec3 v2) {
  Triangle t = bvh_triangles[i];
  v0 = vec3(t.v0[0], t.v0[1], t.v0[2]);
  v1 = vec3(t.v1[0], t.v1[1], t.v1[2]);
  v2 = vec3(t.v2[0], t.v2[1], t.v2[2]);
}
#endif

// What OccludedInChunk did in this invocation, for the work counters (the includer reads and
// resets them).
uint bvh_nodes_visited = 0u;
uint bvh_triangles_tested = 0u;

// SIMD utilization counters (define OOC_BVH_SIMD_COUNTERS, with GL_KHR_shader_subgroup_basic and
// _ballot enabled): at every turn of OccludedInChunk4's node loop and of the leaves' triangle
// loop, the subgroup's lowest active lane adds one turn and the number of lanes active in it,
// so lanes / (turns * subgroup size) is the share of the SIMD lanes doing work there
// (bench/shadow_ray_bench's simd_* figures).
#ifdef OOC_BVH_SIMD_COUNTERS
uint simd_node_turns = 0u, simd_node_lanes = 0u, simd_leaf_turns = 0u, simd_leaf_lanes = 0u;
#define OOC_BVH_COUNT_TURN(turns, lanes)                              \
  {                                                                   \
    uint active_lanes_ = subgroupBallotBitCount(subgroupBallot(true)); \
    if (subgroupElect()) {                                            \
      ++turns;                                                        \
      lanes += active_lanes_;                                         \
    }                                                                 \
  }
#else
#define OOC_BVH_COUNT_TURN(turns, lanes)
#endif

// Moves p off its surface along n (pointing to the side the ray leaves toward): by a few
// float ulps (integer steps of the bit pattern, which scale with |p|), or by a fixed small
// distance near the origin where ulps are tiny. Needs no scene-dependent epsilon.
vec3 OffsetRayOrigin(vec3 p, vec3 n) {
  const float kOrigin = 1.0 / 32.0;
  const float kFloatScale = 1.0 / 65536.0;
  const float kIntScale = 256.0;
  ivec3 of_i = ivec3(kIntScale * n);
  vec3 p_i = vec3(intBitsToFloat(floatBitsToInt(p.x) + ((p.x < 0.0) ? -of_i.x : of_i.x)),
                  intBitsToFloat(floatBitsToInt(p.y) + ((p.y < 0.0) ? -of_i.y : of_i.y)),
                  intBitsToFloat(floatBitsToInt(p.z) + ((p.z < 0.0) ? -of_i.z : of_i.z)));
  return vec3(abs(p.x) < kOrigin ? p.x + kFloatScale * n.x : p_i.x,
              abs(p.y) < kOrigin ? p.y + kFloatScale * n.y : p_i.y,
              abs(p.z) < kOrigin ? p.z + kFloatScale * n.z : p_i.z);
}

// Offsets a surface point toward `toward` (the other end of the segment). A zero normal means
// the point is not on a surface: returned unchanged.
//
// Why relative (a hard case, tests/hard_cases_test.cpp ScaledAndTranslatedScenesGiveTheSameImage):
// OffsetRayOrigin's constants assume a scene of about unit size near the origin. A scene
// scaled by 1e-4 lies wholly inside its fixed-offset band (|p| < 1/32), so every shadow ray
// started 1.5e-5 off its surface, 15% of that box (contact shadows leaked: -0.5% bias); at
// 1e6 its 256 ulps are 16 units, 1.6% of a 1000-unit box (+0.2% bias). The error of a float
// hit point scales with the coordinates' magnitude, and both segment ends are scene points,
// so the offset is relative to the larger magnitude of the two ends: 2^-18 of it (32 ulps),
// along the normal. Scale-invariant, and no scene-dependent epsilon.
vec3 OffsetSegmentEnd(vec3 p, vec3 n, vec3 toward) {
  float len2 = dot(n, n);
  if (!(len2 > 0.0)) return p;
  n *= inversesqrt(len2);
  if (dot(n, toward - p) < 0.0) n = -n;
  const float kRelativeOffset = 1.0 / 262144.0;
  vec3 a = max(abs(p), abs(toward));
  return p + n * (max(a.x, max(a.y, a.z)) * kRelativeOffset);
}

// A ray prepared for the watertight test: the axis permutation and shear of Woop et al.
struct WatertightRay {
  vec3 org;
  int kx, ky, kz;
  float sx, sy, sz;
  float tmin, tmax;
};

WatertightRay MakeWatertightRay(vec3 org, vec3 dir, float tmin, float tmax) {
  WatertightRay r;
  r.org = org;
  vec3 a = abs(dir);
  // kz: the dominant axis; ties broken toward the lowest axis, deterministically.
  r.kz = (a.x >= a.y && a.x >= a.z) ? 0 : (a.y >= a.z ? 1 : 2);
  r.kx = r.kz + 1 == 3 ? 0 : r.kz + 1;
  r.ky = r.kx + 1 == 3 ? 0 : r.kx + 1;
  // Keep the winding: swap when the dominant component is negative.
  if (dir[r.kz] < 0.0) {
    int t = r.kx;
    r.kx = r.ky;
    r.ky = t;
  }
  r.sx = dir[r.kx] / dir[r.kz];
  r.sy = dir[r.ky] / dir[r.kz];
  r.sz = 1.0 / dir[r.kz];
  r.tmin = tmin;
  r.tmax = tmax;
  return r;
}

// True when the ray hits triangle (v0, v1, v2) at a parameter t with tmin < t < tmax
// (both faces). `precise` forbids contracting the products into FMAs, which would break the
// bit-identical edge functions that neighbouring triangles must share.
bool IntersectTriangleWatertight(WatertightRay r, vec3 v0, vec3 v1, vec3 v2) {
  precise vec3 a = v0 - r.org;
  precise vec3 b = v1 - r.org;
  precise vec3 c = v2 - r.org;
  precise float ax = a[r.kx] - r.sx * a[r.kz];
  precise float ay = a[r.ky] - r.sy * a[r.kz];
  precise float bx = b[r.kx] - r.sx * b[r.kz];
  precise float by = b[r.ky] - r.sy * b[r.kz];
  precise float cx = c[r.kx] - r.sx * c[r.kz];
  precise float cy = c[r.ky] - r.sy * c[r.kz];
  precise float u = cx * by - cy * bx;
  precise float v = ax * cy - ay * cx;
  precise float w = bx * ay - by * ax;
#ifdef OOC_WATERTIGHT_FLOAT64
  if (u == 0.0 || v == 0.0 || w == 0.0) {
    precise double ud = double(cx) * double(by) - double(cy) * double(bx);
    precise double vd = double(ax) * double(cy) - double(ay) * double(cx);
    precise double wd = double(bx) * double(ay) - double(by) * double(ax);
    // Only the signs matter below; keep them exactly (a tiny double must not round to 0).
    u = ud > 0.0LF ? max(float(ud), 1e-30) : (ud < 0.0LF ? min(float(ud), -1e-30) : 0.0);
    v = vd > 0.0LF ? max(float(vd), 1e-30) : (vd < 0.0LF ? min(float(vd), -1e-30) : 0.0);
    w = wd > 0.0LF ? max(float(wd), 1e-30) : (wd < 0.0LF ? min(float(wd), -1e-30) : 0.0);
  }
#endif
  if ((u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0)) return false;
  precise float det = u + v + w;
  if (det == 0.0) return false;
  precise float az = r.sz * a[r.kz];
  precise float bz = r.sz * b[r.kz];
  precise float cz = r.sz * c[r.kz];
  precise float t = u * az + v * bz + w * cz;
  // t / det is the hit parameter; compare without dividing, after making det positive.
  if (det < 0.0) {
    t = -t;
    det = -det;
  }
  return t > r.tmin * det && t < r.tmax * det;
}

// 1 / d with zero components replaced by a huge finite reciprocal of the right sign, so the
// slab products stay finite (no 0 * inf NaN) and a ray parallel to a slab is inside iff its
// origin is.
vec3 SafeReciprocal(vec3 d) {
  const float kTiny = 1e-30;
  vec3 s = vec3(d.x < 0.0 ? -1.0 : 1.0, d.y < 0.0 ? -1.0 : 1.0, d.z < 0.0 ? -1.0 : 1.0);
  return s / max(abs(d), vec3(kTiny));
}

// Conservative ray/box overlap on [tmin, tmax]; tnear orders the children.
bool IntersectBox(vec3 org, vec3 inv_dir, float tmin, float tmax, vec3 lo, vec3 hi, out float tnear) {
  // 2 * gamma(7) with gamma(n) = n u / (1 - n u), u = 2^-24.
  const float kSlack = 2.0 * (7.0 * 5.9604645e-8) / (1.0 - 7.0 * 5.9604645e-8);
  vec3 t0 = (lo - org) * inv_dir;
  vec3 t1 = (hi - org) * inv_dir;
  vec3 tn = min(t0, t1);
  vec3 tf = max(t0, t1);
  tn -= abs(tn) * kSlack;
  tf += abs(tf) * kSlack;
  tnear = max(max(tn.x, tn.y), max(tn.z, tmin));
  float tfar = min(min(tf.x, tf.y), min(tf.z, tmax));
  return tnear <= tfar;
}

// A leaf's `count` triangles from ref `first` of the chunk (refs from ref_base, triangles from
// triangle_base; the bounds are the bound arrays' sizes): 0 when none is hit, kOccluded at the
// first hit, kOccluded | kOcclusionTraversalFailed where a ref or triangle index lies outside
// the arrays. Both traversals test their leaf slots with it.
uint OccludedInLeaf(WatertightRay wr, uint first, uint count, uint ref_base, uint refs_bound, uint triangle_base,
                    uint triangles_bound) {
  const uint kFailed = kOccluded | kOcclusionTraversalFailed;
  if (first >= refs_bound - ref_base || count > refs_bound - ref_base - first) return kFailed;
  bvh_triangles_tested += count;
  for (uint i = 0u; i < count; ++i) {
    OOC_BVH_COUNT_TURN(simd_leaf_turns, simd_leaf_lanes)
    uint tri = BvhRefAt(ref_base + first + i);
    if (tri >= triangles_bound - triangle_base) return kFailed;
    vec3 v0, v1, v2;
    BvhTriangleAt(triangle_base + tri, v0, v1, v2);
    if (IntersectTriangleWatertight(wr, v0, v1, v2)) return kOccluded;
  }
  return 0u;
}

// Traverses the chunk whose node 0 is bvh_nodes[node_base] (its child indices relative to
// node_base, its leaves' ref ranges relative to ref_base, its refs relative to triangle_base)
// for any triangle hit by org + t * dir, tmin < t < tmax. Returns 0 (visible), kOccluded, or
// kOccluded | kOcclusionTraversalFailed when the BVH is deeper than the stack, visits more
// nodes than it has (a cycle), or indexes outside the bound arrays: safe on any buffer
// contents, never loops forever or reads out of bounds.
uint OccludedInChunk(vec3 org, vec3 dir, float tmin, float tmax, uint node_count, uint node_base, uint ref_base,
                     uint triangle_base) {
  if (node_count == 0u) return 0u;
  const uint kFailed = kOccluded | kOcclusionTraversalFailed;
  const uint nodes_bound = BvhNodeCount();
  const uint refs_bound = BvhRefCount();
  const uint triangles_bound = BvhTriangleCount();
  if (node_base >= nodes_bound || node_count > nodes_bound - node_base || ref_base > refs_bound ||
      triangle_base > triangles_bound)
    return kFailed;
  WatertightRay wr = MakeWatertightRay(org, dir, tmin, tmax);
  vec3 inv_dir = SafeReciprocal(dir);
  uint stack[kBvhStackSize];
  uint sp = 0u;
  uint node = 0u;
  for (uint visits = 0u; visits < node_count; ++visits) {
    if (node >= node_count) return kFailed;
    BvhNode n = BvhNodeAt(node_base + node);
    ++bvh_nodes_visited;
    float t0 = 0.0, t1 = 0.0;
    bool hit0 = n.child[0] != kInvalidIndex &&
                IntersectBox(org, inv_dir, tmin, tmax, vec3(n.lo0[0], n.lo0[1], n.lo0[2]),
                             vec3(n.hi0[0], n.hi0[1], n.hi0[2]), t0);
    bool hit1 = n.child[1] != kInvalidIndex &&
                IntersectBox(org, inv_dir, tmin, tmax, vec3(n.lo1[0], n.lo1[1], n.lo1[2]),
                             vec3(n.hi1[0], n.hi1[1], n.hi1[2]), t1);
    // Leaves sit in the parent's child slots: test their triangles right here.
    for (int k = 0; k < 2; ++k) {
      bool hit = k == 0 ? hit0 : hit1;
      if (!hit || n.count[k] == 0u) continue;
      uint leaf = OccludedInLeaf(wr, n.child[k], n.count[k], ref_base, refs_bound, triangle_base, triangles_bound);
      if (leaf != 0u) return leaf;
      if (k == 0)
        hit0 = false;
      else
        hit1 = false;
    }
    if (hit0 && hit1) {
      if (sp == kBvhStackSize) return kFailed;
      bool first0 = t0 <= t1;
      stack[sp++] = first0 ? n.child[1] : n.child[0];
      node = first0 ? n.child[0] : n.child[1];
    } else if (hit0) {
      node = n.child[0];
    } else if (hit1) {
      node = n.child[1];
    } else {
      if (sp == 0u) return 0u;
      node = stack[--sp];
    }
  }
  return kFailed;
}

#ifdef OOC_BVH_TEXEL_BUFFERS
// The order OccludedInChunk4 takes a node's hit internal children in: 0 = slot order (the
// binary BVH's left-to-right order), 1 = the nearest box entry first, the rest in slot order,
// 2 = slot order pushed without a branch per slot (bench/shadow_ray_bench's bvh4_push).
// An occlusion query may stop at any hit, so no order is needed for the answer.
#ifndef OOC_BVH4_ORDER
#define OOC_BVH4_ORDER 0
#endif
// How OccludedInChunk4 tests a node's hit leaf slots: 0 = one slot after the other, each in its
// own triangle loop (bench/shadow_ray_bench's bvh4_slots), 1 = all their triangles in one loop.
// 1 is the default: VISIBILITYTEST 1.4x on lavapipe (median of the pairs in docs/bench-shade.md;
// the four slot loops cost a triangle test's code per node even where few lanes enter them),
// and on a GPU it is the same instructions in fewer branches.
#ifndef OOC_BVH4_LEAVES
#define OOC_BVH4_LEAVES 1
#endif

// OccludedInChunk over the chunk's 4-wide BVH (Bvh4Node, 8 RGBA32UI texels each, in the node
// texel buffer in place of the BvhNodes): node_count and node_base count Bvh4Nodes. The four
// boxes of a node are tested together, one vec4 operation per slab, with IntersectBox's
// arithmetic per box (the same widened slabs, so the same boxes pass); the leaves among the hit
// slots are tested right away, as in OccludedInChunk. Same answers and the same failure
// contract, with a stack of kBvh4StackSize.
uint OccludedInChunk4(vec3 org, vec3 dir, float tmin, float tmax, uint node_count, uint node_base, uint ref_base,
                      uint triangle_base) {
  if (node_count == 0u) return 0u;
  const uint kFailed = kOccluded | kOcclusionTraversalFailed;
  const uint nodes_bound = uint(textureSize(bvh_node_texels)) / 8u;
  const uint refs_bound = BvhRefCount();
  const uint triangles_bound = BvhTriangleCount();
  if (node_base >= nodes_bound || node_count > nodes_bound - node_base || ref_base > refs_bound ||
      triangle_base > triangles_bound)
    return kFailed;
  WatertightRay wr = MakeWatertightRay(org, dir, tmin, tmax);
  vec3 inv_dir = SafeReciprocal(dir);
  // IntersectBox's 2 * gamma(7).
  const float kSlack = 2.0 * (7.0 * 5.9604645e-8) / (1.0 - 7.0 * 5.9604645e-8);
#if OOC_BVH4_ORDER == 2
  uint stack[kBvh4StackSize + 3u];
#else
  uint stack[kBvh4StackSize];
#endif
  uint sp = 0u;
  uint node = 0u;
  for (uint visits = 0u; visits < node_count; ++visits) {
    if (node >= node_count) return kFailed;
    int b = int(8u * (node_base + node));
    ++bvh_nodes_visited;
    OOC_BVH_COUNT_TURN(simd_node_turns, simd_node_lanes)
    vec4 t0 = (uintBitsToFloat(texelFetch(bvh_node_texels, b)) - org.x) * inv_dir.x;
    vec4 t1 = (uintBitsToFloat(texelFetch(bvh_node_texels, b + 1)) - org.x) * inv_dir.x;
    vec4 tn = min(t0, t1), tf = max(t0, t1);
    vec4 tnear = max(tn - abs(tn) * kSlack, vec4(tmin));
    vec4 tfar = min(tf + abs(tf) * kSlack, vec4(tmax));
    t0 = (uintBitsToFloat(texelFetch(bvh_node_texels, b + 2)) - org.y) * inv_dir.y;
    t1 = (uintBitsToFloat(texelFetch(bvh_node_texels, b + 3)) - org.y) * inv_dir.y;
    tn = min(t0, t1);
    tf = max(t0, t1);
    tnear = max(tnear, tn - abs(tn) * kSlack);
    tfar = min(tfar, tf + abs(tf) * kSlack);
    t0 = (uintBitsToFloat(texelFetch(bvh_node_texels, b + 4)) - org.z) * inv_dir.z;
    t1 = (uintBitsToFloat(texelFetch(bvh_node_texels, b + 5)) - org.z) * inv_dir.z;
    tn = min(t0, t1);
    tf = max(t0, t1);
    tnear = max(tnear, tn - abs(tn) * kSlack);
    tfar = min(tfar, tf + abs(tf) * kSlack);
    uvec4 child = texelFetch(bvh_node_texels, b + 6);
    uvec4 count = texelFetch(bvh_node_texels, b + 7);
    bvec4 hit = bvec4(uvec4(lessThanEqual(tnear, tfar)) & uvec4(notEqual(child, uvec4(kInvalidIndex))));
    // Leaves sit in the parent's child slots: test their triangles right here.
#if OOC_BVH4_LEAVES == 1
    // All hit leaf slots' triangles in one loop over (slot, triangle) pairs, so the SIMD group
    // runs as many turns as its lane with the most leaf triangles in this node needs, not the
    // sum over the slots of each slot's longest leaf. The ranges are checked first.
    uvec4 leaf_count = uvec4(0u);
    for (int k = 0; k < 4; ++k) {
      if (!hit[k] || count[k] == 0u) continue;
      if (child[k] >= refs_bound - ref_base || count[k] > refs_bound - ref_base - child[k]) return kFailed;
      leaf_count[k] = count[k];
      hit[k] = false;
    }
    uint p1 = leaf_count.x, p2 = p1 + leaf_count.y, p3 = p2 + leaf_count.z, total = p3 + leaf_count.w;
    for (uint t = 0u; t < total; ++t) {
      OOC_BVH_COUNT_TURN(simd_leaf_turns, simd_leaf_lanes)
      uint first = t < p1 ? child.x : (t < p2 ? child.y - p1 : (t < p3 ? child.z - p2 : child.w - p3));
      uint tri = BvhRefAt(ref_base + first + t);
      if (tri >= triangles_bound - triangle_base) return kFailed;
      vec3 v0, v1, v2;
      BvhTriangleAt(triangle_base + tri, v0, v1, v2);
      if (IntersectTriangleWatertight(wr, v0, v1, v2)) {
        // The work counter as the slot-by-slot loop counts: whole leaves, up to the hit one.
        bvh_triangles_tested += t < p1 ? p1 : (t < p2 ? p2 : (t < p3 ? p3 : total));
        return kOccluded;
      }
    }
    bvh_triangles_tested += total;
#else
    for (int k = 0; k < 4; ++k) {
      if (!hit[k] || count[k] == 0u) continue;
      uint leaf = OccludedInLeaf(wr, child[k], count[k], ref_base, refs_bound, triangle_base, triangles_bound);
      if (leaf != 0u) return leaf;
      hit[k] = false;
    }
#endif
    // The hit internal children: one next, the others onto the stack.
    uint next = kInvalidIndex;
#if OOC_BVH4_ORDER == 1
    float best = 0.0;
    for (int k = 0; k < 4; ++k) {
      if (!hit[k]) continue;
      if (next == kInvalidIndex || tnear[k] < best) {
        if (next != kInvalidIndex) {
          if (sp == kBvh4StackSize) return kFailed;
          stack[sp++] = next;
        }
        next = child[k];
        best = tnear[k];
      } else {
        if (sp == kBvh4StackSize) return kFailed;
        stack[sp++] = child[k];
      }
    }
#elif OOC_BVH4_ORDER == 2
    // Slot order as with 0, without a branch per slot: the hit children compacted with selects
    // (slot k is the r-th hit when it is hit and r slots before it are), the first next, the
    // others written above the top unconditionally (the stack has room for three beyond its
    // size) and the top moved past those that count. Fails exactly where 0 does.
    uvec4 h = uvec4(hit);
    uint n = h.x + h.y + h.z + h.w;
    uint r1 = h.x, r2 = r1 + h.y;
    next = hit.x ? child.x : (hit.y ? child.y : (hit.z ? child.z : (hit.w ? child.w : kInvalidIndex)));
    if (sp + n > kBvh4StackSize + 1u) return kFailed;
    stack[sp] = (hit.y && r1 == 1u) ? child.y : ((hit.z && r2 == 1u) ? child.z : child.w);
    stack[sp + 1u] = (hit.z && r2 == 2u) ? child.z : child.w;
    stack[sp + 2u] = child.w;
    sp += max(n, 1u) - 1u;
#else
    for (int k = 0; k < 4; ++k) {
      if (!hit[k]) continue;
      if (next == kInvalidIndex) {
        next = child[k];
      } else {
        if (sp == kBvh4StackSize) return kFailed;
        stack[sp++] = child[k];
      }
    }
#endif
    if (next != kInvalidIndex) {
      node = next;
    } else {
      if (sp == 0u) return 0u;
      node = stack[--sp];
    }
  }
  return kFailed;
}

#ifdef OOC_BVH_SUBGROUP
// --- Subgroup-cooperative traversal (define OOC_BVH_SUBGROUP; needs GL_KHR_shader_subgroup_basic,
// _ballot and _shuffle enabled by the including .comp, and a subgroup of 8 lanes, which the host
// checks before it picks these kernels) ------------------------------------------------------
//
// On a CPU device each invocation is one lane of an 8-wide SIMD vector, and a lane traversing
// its own ray keeps the whole vector in the loop until the group's longest traversal ends.
// OccludedInChunk4Subgroup instead has the subgroup traverse one ray at a time (or two, one per
// half, OOC_BVH_SUBGROUP_RAYS 2), the lanes on that ray's node slots: lane k & 3 tests slot k's
// box, and a hit leaf's triangles are split over the lanes on its slot. Control flow is uniform
// across the lanes on one ray; the stack, node index and answer are the same in each of them.
// The boxes use OccludedInChunk4's arithmetic per slot (the same widened slabs, so the same
// boxes pass), so the same leaves are reached and tested with the same triangle test: the same
// answers (a leaf's triangles are all tested before the ray stops, so a corrupt ref is reported
// where OccludedInChunk4 might have stopped at an earlier hit; both answers are occluded).
#ifndef OOC_BVH_SUBGROUP_RAYS
#define OOC_BVH_SUBGROUP_RAYS 1
#endif

// Triangles first + start, first + start + step, ... of the leaf [first, first + count): one
// lane's share of a leaf; OccludedInLeaf's checks and answers.
uint OccludedInLeafShare(WatertightRay wr, uint first, uint count, uint start, uint step, uint ref_base,
                         uint refs_bound, uint triangle_base, uint triangles_bound) {
  const uint kFailed = kOccluded | kOcclusionTraversalFailed;
  if (first >= refs_bound - ref_base || count > refs_bound - ref_base - first) return kFailed;
  for (uint i = start; i < count; i += step) {
    OOC_BVH_COUNT_TURN(simd_leaf_turns, simd_leaf_lanes)
    ++bvh_triangles_tested;
    uint tri = BvhRefAt(ref_base + first + i);
    if (tri >= triangles_bound - triangle_base) return kFailed;
    vec3 v0, v1, v2;
    BvhTriangleAt(triangle_base + tri, v0, v1, v2);
    if (IntersectTriangleWatertight(wr, v0, v1, v2)) return kOccluded;
  }
  return 0u;
}

// The four slot bits of this lane's ray in a ballot over the subgroup: lanes 4h..4h+3 with two
// rays a pass, lanes k and k + 4 (the same slot) ORed with one.
uint SubgroupSlotBits(uvec4 ballot, uint shift) {
#if OOC_BVH_SUBGROUP_RAYS == 2
  return (ballot.x >> shift) & 0xFu;
#else
  return (ballot.x | (ballot.x >> 4u)) & 0xFu;
#endif
}

// OccludedInChunk4's answer for this lane's ray (org + t * dir, when `traced`; 0 when not),
// traversed by the whole subgroup in turn with every other tracing lane's ray. Every lane of the
// subgroup must call it (uniform control flow) with the same chunk arguments.
uint OccludedInChunk4Subgroup(bool traced, vec3 org, vec3 dir, float tmin, float tmax, uint node_count,
                              uint node_base, uint ref_base, uint triangle_base) {
  if (node_count == 0u) return 0u;
  const uint kFailed = kOccluded | kOcclusionTraversalFailed;
  const uint nodes_bound = uint(textureSize(bvh_node_texels)) / 8u;
  const uint refs_bound = BvhRefCount();
  const uint triangles_bound = BvhTriangleCount();
  if (node_base >= nodes_bound || node_count > nodes_bound - node_base || ref_base > refs_bound ||
      triangle_base > triangles_bound)
    return traced ? kFailed : 0u;
  const float kSlack = 2.0 * (7.0 * 5.9604645e-8) / (1.0 - 7.0 * 5.9604645e-8);
  const uint lane = gl_SubgroupInvocationID;
  const uint k = lane & 3u;  // the node slot this lane tests
#if OOC_BVH_SUBGROUP_RAYS == 2
  const uint half_index = lane >> 2u;  // which of the pass's two rays
  const uint shift = 4u * half_index;  // its lanes' bits in a ballot
  const uint share = 0u, share_step = 1u;
#else
  const uint shift = 0u;
  const uint share = lane >> 2u, share_step = 2u;  // lanes k and k + 4 split slot k's leaf
#endif
  uint stack[kBvh4StackSize];
  uint result = 0u;
  uint pending = subgroupBallot(traced).x;
  while (pending != 0u) {
    // This pass's ray(s): the lowest pending lanes.
    const uint j0 = findLSB(pending);
    pending &= pending - 1u;
    uint j = j0;
    bool done = false;
#if OOC_BVH_SUBGROUP_RAYS == 2
    const bool second = pending != 0u;
    const uint j1 = second ? findLSB(pending) : j0;
    pending &= pending - 1u;
    if (half_index == 1u) {
      done = !second;
      j = j1;
    }
#endif
    vec3 o = subgroupShuffle(org, j);
    vec3 d = subgroupShuffle(dir, j);
    WatertightRay wr = MakeWatertightRay(o, d, tmin, tmax);
    vec3 inv_dir = SafeReciprocal(d);
    uint answer = 0u;
    uint sp = 0u;
    uint node = 0u;
    uint visits = 0u;
    while (!done) {
      if (visits == node_count || node >= node_count) {
        answer = kFailed;
        break;
      }
      ++visits;
      int b = int(8u * (node_base + node));
      if (lane == shift) ++bvh_nodes_visited;
      OOC_BVH_COUNT_TURN(simd_node_turns, simd_node_lanes)
      float t0 = (uintBitsToFloat(texelFetch(bvh_node_texels, b)[k]) - o.x) * inv_dir.x;
      float t1 = (uintBitsToFloat(texelFetch(bvh_node_texels, b + 1)[k]) - o.x) * inv_dir.x;
      float tn = min(t0, t1), tf = max(t0, t1);
      float tnear = max(tn - abs(tn) * kSlack, tmin);
      float tfar = min(tf + abs(tf) * kSlack, tmax);
      t0 = (uintBitsToFloat(texelFetch(bvh_node_texels, b + 2)[k]) - o.y) * inv_dir.y;
      t1 = (uintBitsToFloat(texelFetch(bvh_node_texels, b + 3)[k]) - o.y) * inv_dir.y;
      tn = min(t0, t1);
      tf = max(t0, t1);
      tnear = max(tnear, tn - abs(tn) * kSlack);
      tfar = min(tfar, tf + abs(tf) * kSlack);
      t0 = (uintBitsToFloat(texelFetch(bvh_node_texels, b + 4)[k]) - o.z) * inv_dir.z;
      t1 = (uintBitsToFloat(texelFetch(bvh_node_texels, b + 5)[k]) - o.z) * inv_dir.z;
      tn = min(t0, t1);
      tf = max(t0, t1);
      tnear = max(tnear, tn - abs(tn) * kSlack);
      tfar = min(tfar, tf + abs(tf) * kSlack);
      uvec4 child = texelFetch(bvh_node_texels, b + 6);
      uint count = texelFetch(bvh_node_texels, b + 7)[k];
      bool hit = tnear <= tfar && child[k] != kInvalidIndex;
      // Leaves: each lane its share of its slot's triangles.
      uint leaf = 0u;
      if (hit && count != 0u)
        leaf = OccludedInLeafShare(wr, child[k], count, share, share_step, ref_base, refs_bound, triangle_base,
                                   triangles_bound);
      if (SubgroupSlotBits(subgroupBallot(leaf != 0u), shift) != 0u) {
        answer = SubgroupSlotBits(subgroupBallot((leaf & kOcclusionTraversalFailed) != 0u), shift) != 0u
                     ? kFailed
                     : kOccluded;
        break;
      }
      // The hit internal slots in slot order: the first next, the others onto the stack.
      uint inner = SubgroupSlotBits(subgroupBallot(hit && count == 0u), shift);
      if (inner != 0u) {
        node = child[findLSB(inner)];
        inner &= inner - 1u;
        while (inner != 0u) {
          if (sp == kBvh4StackSize) {
            answer = kFailed;
            done = true;
            break;
          }
          stack[sp++] = child[findLSB(inner)];
          inner &= inner - 1u;
        }
      } else if (sp == 0u) {
        done = true;
      } else {
        node = stack[--sp];
      }
    }
#if OOC_BVH_SUBGROUP_RAYS == 2
    const uint a0 = subgroupShuffle(answer, 0u), a1 = subgroupShuffle(answer, 4u);
    if (lane == j0) result = a0;
    if (second && lane == j1) result = a1;
#else
    if (lane == j0) result = answer;
#endif
  }
  return result;
}
#endif  // OOC_BVH_SUBGROUP
#endif  // OOC_BVH_TEXEL_BUFFERS

#endif  // OOC_SHADE_BVH_TRAVERSE_GLSL
