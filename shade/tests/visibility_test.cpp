// VISIBILITYTEST on lavapipe against a brute-force double-precision CPU segment test: random
// triangles under two BVH shapes, watertightness on a closed cube, self-intersection-safe
// offsets, OR-accumulation across chunks, and a run under the validation layer; each over the
// binary BVH and over its 4-wide collapse (CollapseToBvh4), which must answer the same.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <random>
#include <span>
#include <vector>

#include "ooc/format/chunks.h"
#include "ooc/format/layout.h"
#include "ooc/shade/shading/bvh4.h"
#include "ooc/shade/vulkan/compute_pipeline.h"
#include "ooc/shade/vulkan/device_memory.h"
#include "ooc/shade/vulkan/vulkan_context.h"
#include "visibility_layout.glsl"

namespace ooc::shaders {
extern const std::span<const std::uint32_t> visibility_spirv;
extern const std::span<const std::uint32_t> visibility_f64_spirv;
extern const std::span<const std::uint32_t> visibility_texel_spirv;
extern const std::span<const std::uint32_t> visibility_bvh4_spirv;
extern const std::span<const std::uint32_t> visibility_bvh4_near_spirv;
extern const std::span<const std::uint32_t> visibility_bvh4_slots_spirv;
extern const std::span<const std::uint32_t> visibility_bvh4_push_spirv;
extern const std::span<const std::uint32_t> visibility_bvh4_subgroup_spirv;
extern const std::span<const std::uint32_t> visibility_bvh4_subgroup2_spirv;
}  // namespace ooc::shaders

namespace ooc::shade {
namespace {

using layout::BvhNode;
using layout::ShadowSegment;
using layout::Triangle;
using layout::VisibilityParams;
using Vec3 = std::array<double, 3>;

// --- scene construction ----------------------------------------------------------------------

Triangle MakeTriangle(const std::array<float, 3>& a, const std::array<float, 3>& b,
                      const std::array<float, 3>& c, std::uint32_t id) {
  Triangle t{};
  for (int k = 0; k < 3; ++k) {
    t.v0[k] = a[k];
    t.v1[k] = b[k];
    t.v2[k] = c[k];
  }
  t.prim_id = id;
  return t;
}

Bounds3 TriangleBounds(const Triangle& t) {
  Bounds3 b;
  b.Extend(t.v0);
  b.Extend(t.v1);
  b.Extend(t.v2);
  return b;
}

// A median-split BVH2 in the layout.h format: each node holds both children's boxes; a child
// slot with count > 0 is a leaf over refs [child, child + count).
class MedianSplitBuilder {
 public:
  static GeometryChunk Build(std::vector<Triangle> triangles, std::uint32_t leaf_size) {
    MedianSplitBuilder b;
    b.chunk_.triangles = std::move(triangles);
    const auto n = std::uint32_t(b.chunk_.triangles.size());
    b.chunk_.refs.resize(n);
    std::iota(b.chunk_.refs.begin(), b.chunk_.refs.end(), 0u);
    for (const auto& t : b.chunk_.triangles) b.chunk_.bounds.Extend(TriangleBounds(t));
    if (n <= leaf_size) {
      b.chunk_.nodes.push_back(OneLeafRoot(b.chunk_));
    } else {
      b.Split(0, n, leaf_size);
    }
    return std::move(b.chunk_);
  }

  // Root whose first slot is one leaf over every triangle; the second slot is empty.
  static GeometryChunk BuildOneLeaf(std::vector<Triangle> triangles) {
    GeometryChunk c;
    c.triangles = std::move(triangles);
    c.refs.resize(c.triangles.size());
    std::iota(c.refs.begin(), c.refs.end(), 0u);
    for (const auto& t : c.triangles) c.bounds.Extend(TriangleBounds(t));
    c.nodes.push_back(OneLeafRoot(c));
    return c;
  }

  static std::uint32_t Depth(const GeometryChunk& c, std::uint32_t node = 0) {
    std::uint32_t d = 0;
    for (int k = 0; k < 2; ++k)
      if (c.nodes[node].count[k] == 0 && c.nodes[node].child[k] != layout::kInvalidIndex)
        d = std::max(d, Depth(c, c.nodes[node].child[k]));
    return d + 1;
  }

 private:
  struct Slot {
    std::uint32_t child, count;
    Bounds3 bounds;
  };

  static BvhNode OneLeafRoot(const GeometryChunk& c) {
    BvhNode root{};
    SetSlot(root, 0, {0, std::uint32_t(c.refs.size()), c.bounds});
    SetSlot(root, 1, {layout::kInvalidIndex, 0, Bounds3{}});
    return root;
  }

  static void SetSlot(BvhNode& node, int k, const Slot& s) {
    for (int a = 0; a < 3; ++a) {
      (k == 0 ? node.lo0 : node.lo1)[a] = s.bounds.lo[a];
      (k == 0 ? node.hi0 : node.hi1)[a] = s.bounds.hi[a];
    }
    node.child[k] = s.child;
    node.count[k] = s.count;
  }

  Bounds3 RangeBounds(std::uint32_t begin, std::uint32_t end) const {
    Bounds3 b;
    for (std::uint32_t i = begin; i < end; ++i) b.Extend(TriangleBounds(chunk_.triangles[chunk_.refs[i]]));
    return b;
  }

  // Creates an internal node over refs [begin, end) and returns its slot in the parent.
  Slot Split(std::uint32_t begin, std::uint32_t end, std::uint32_t leaf_size) {
    const auto index = std::uint32_t(chunk_.nodes.size());
    chunk_.nodes.emplace_back();
    Bounds3 centroids;
    auto centroid = [&](std::uint32_t ref, int a) {
      const Triangle& t = chunk_.triangles[ref];
      return (double(t.v0[a]) + t.v1[a] + t.v2[a]) / 3.0;
    };
    for (std::uint32_t i = begin; i < end; ++i) {
      float c[3] = {float(centroid(chunk_.refs[i], 0)), float(centroid(chunk_.refs[i], 1)),
                    float(centroid(chunk_.refs[i], 2))};
      centroids.Extend(c);
    }
    int axis = 0;
    for (int a = 1; a < 3; ++a)
      if (centroids.hi[a] - centroids.lo[a] > centroids.hi[axis] - centroids.lo[axis]) axis = a;
    const std::uint32_t mid = begin + (end - begin) / 2;
    std::nth_element(chunk_.refs.begin() + begin, chunk_.refs.begin() + mid, chunk_.refs.begin() + end,
                     [&](std::uint32_t x, std::uint32_t y) { return centroid(x, axis) < centroid(y, axis); });
    std::uint32_t ranges[2][2] = {{begin, mid}, {mid, end}};
    for (int k = 0; k < 2; ++k) {
      const std::uint32_t b = ranges[k][0], e = ranges[k][1];
      Slot s = e - b <= leaf_size ? Slot{b, e - b, RangeBounds(b, e)} : Split(b, e, leaf_size);
      SetSlot(chunk_.nodes[index], k, s);
    }
    return {index, 0, RangeBounds(begin, end)};
  }

  GeometryChunk chunk_;
};

std::vector<Triangle> RandomTriangles(std::mt19937& rng, int count, std::uint32_t first_id = 0) {
  std::uniform_real_distribution<float> center(-1.0f, 1.0f), offset(-0.25f, 0.25f);
  std::vector<Triangle> out;
  for (int i = 0; i < count; ++i) {
    std::array<float, 3> c = {center(rng), center(rng), center(rng)};
    std::array<float, 3> v[3];
    for (auto& p : v)
      for (int a = 0; a < 3; ++a) p[a] = c[a] + offset(rng);
    out.push_back(MakeTriangle(v[0], v[1], v[2], first_id + std::uint32_t(i)));
  }
  return out;
}

ShadowSegment MakeSegment(const Vec3& p, const Vec3& q, const Vec3& np = {0, 0, 0},
                          const Vec3& nq = {0, 0, 0}) {
  ShadowSegment s{};
  for (int a = 0; a < 3; ++a) {
    s.origin[a] = float(p[a]);
    s.end[a] = float(q[a]);
    s.origin_normal[a] = float(np[a]);
    s.end_normal[a] = float(nq[a]);
  }
  return s;
}

// --- the double-precision reference ---------------------------------------------------------

Vec3 Sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
Vec3 Cross(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
double Dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
Vec3 V(const float f[3]) { return {f[0], f[1], f[2]}; }

struct ReferenceResult {
  bool occluded = false;
  bool grazing = false;  // some triangle's decision is within kMargin of flipping
};

// Brute force over all triangles: hit iff barycentrics > 0 and 0 < t < tmax (t relative to the
// segment). A decision is "grazing" when a barycentric or t is within kMargin of its bound
// while the others do not already decide a miss robustly.
ReferenceResult ReferenceSegment(std::span<const Triangle> triangles, const ShadowSegment& s, double tmax) {
  constexpr double kMargin = 1e-5;
  const Vec3 p = V(s.origin), d = Sub(V(s.end), p);
  ReferenceResult r;
  for (const Triangle& t : triangles) {
    const Vec3 a = V(t.v0), e1 = Sub(V(t.v1), a), e2 = Sub(V(t.v2), a);
    const Vec3 pv = Cross(d, e2);
    const double det = Dot(e1, pv);
    if (det == 0.0) continue;  // parallel: no crossing (coplanar segments do not occur here)
    const Vec3 tv = Sub(p, a), qv = Cross(tv, e1);
    const double u = Dot(tv, pv) / det, v = Dot(d, qv) / det, w = 1.0 - u - v;
    const double th = Dot(e2, qv) / det;
    const double bmin = std::min({u, v, w});
    const bool inside = bmin > 0.0, in_range = th > 0.0 && th < tmax;
    if (inside && in_range) r.occluded = true;
    const bool robust_out = bmin < -kMargin || th < -kMargin || th > tmax + kMargin;
    const bool robust_in = bmin > kMargin && th > kMargin && th < tmax - kMargin;
    if (!robust_out && !robust_in) r.grazing = true;
  }
  return r;
}

// --- device side ---------------------------------------------------------------------------

struct DeviceChunk {
  Buffer nodes, refs, triangles;
  BufferView node_view, ref_view, triangle_view;  // for the texel-buffer kernel
  std::uint32_t node_count = 0;
};

// `wide`: the chunk's nodes collapsed into Bvh4Nodes, as the shading kernels get them.
DeviceChunk UploadChunk(const VulkanContext& ctx, DeviceBudget& budget, Uploader& up, const GeometryChunk& c,
                        std::vector<SemaphoreWait>& waits, bool wide = false) {
  DeviceChunk d;
  if (wide) {
    const std::vector<layout::Bvh4Node> nodes4 = CollapseToBvh4(c.nodes, "test chunk");
    d.nodes = Buffer(ctx, budget, nodes4.size() * sizeof(layout::Bvh4Node), BufferKind::kStorage, "nodes");
    waits.push_back(up.WaitFor(up.Upload(d.nodes, 0, std::span<const layout::Bvh4Node>(nodes4))));
  } else {
    d.nodes = Buffer(ctx, budget, c.nodes.size() * sizeof(BvhNode), BufferKind::kStorage, "nodes");
    waits.push_back(up.WaitFor(up.Upload(d.nodes, 0, std::span<const BvhNode>(c.nodes))));
  }
  d.refs = Buffer(ctx, budget, c.refs.size() * 4, BufferKind::kStorage, "refs");
  d.triangles = Buffer(ctx, budget, c.triangles.size() * sizeof(Triangle), BufferKind::kStorage, "triangles");
  waits.push_back(up.WaitFor(up.Upload(d.refs, 0, std::span<const std::uint32_t>(c.refs))));
  waits.push_back(up.WaitFor(up.Upload(d.triangles, 0, std::span<const Triangle>(c.triangles))));
  d.node_count = std::uint32_t(d.nodes.size() / (wide ? sizeof(layout::Bvh4Node) : sizeof(BvhNode)));
  d.node_view = BufferView(ctx, d.nodes, VK_FORMAT_R32G32B32A32_UINT, 16);
  d.ref_view = BufferView(ctx, d.refs, VK_FORMAT_R32_UINT, 4);
  d.triangle_view = BufferView(ctx, d.triangles, VK_FORMAT_R32G32B32A32_SFLOAT, 16);
  return d;
}

// The kernel variants under test: the float watertight test, its double-precision fallback,
// the float test with the chunk's arrays as texel buffers, and that over the chunk's 4-wide BVH
// (what the shading kernels bind, kBvhWidth), in slot order, nearest child first, with a
// triangle loop per leaf slot (OOC_BVH4_LEAVES 0) and pushing without a branch per slot, and
// traversed by the whole subgroup one ray (or two) at a time (OccludedInChunk4Subgroup).
enum class Kernel {
  kFloat,
  kFloat64,
  kTexel,
  kBvh4,
  kBvh4Near,
  kBvh4Slots,
  kBvh4Push,
  kBvh4Subgroup,
  kBvh4Subgroup2
};

bool SubgroupKernel(Kernel k) { return k == Kernel::kBvh4Subgroup || k == Kernel::kBvh4Subgroup2; }
bool TexelKernel(Kernel k) { return k != Kernel::kFloat && k != Kernel::kFloat64; }
bool WideKernel(Kernel k) {
  return k == Kernel::kBvh4 || k == Kernel::kBvh4Near || k == Kernel::kBvh4Slots || k == Kernel::kBvh4Push ||
         SubgroupKernel(k);
}

// The cooperative kernels need 8-lane compute subgroups with ballot and shuffle (lavapipe on
// AVX2 hosts; the host picks them only then).
bool HasEightLaneSubgroups(const VulkanContext& ctx) {
  VkPhysicalDeviceSubgroupProperties sub{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_SUBGROUP_PROPERTIES};
  VkPhysicalDeviceProperties2 p2{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2};
  p2.pNext = &sub;
  vkGetPhysicalDeviceProperties2(ctx.physical_device(), &p2);
  const VkSubgroupFeatureFlags need =
      VK_SUBGROUP_FEATURE_BASIC_BIT | VK_SUBGROUP_FEATURE_BALLOT_BIT | VK_SUBGROUP_FEATURE_SHUFFLE_BIT;
  return sub.subgroupSize == 8 && (sub.supportedStages & VK_SHADER_STAGE_COMPUTE_BIT) != 0 &&
         (sub.supportedOperations & need) == need;
}

std::span<const std::uint32_t> KernelSpirv(Kernel k) {
  switch (k) {
    case Kernel::kFloat64:
      return shaders::visibility_f64_spirv;
    case Kernel::kTexel:
      return shaders::visibility_texel_spirv;
    case Kernel::kBvh4:
      return shaders::visibility_bvh4_spirv;
    case Kernel::kBvh4Near:
      return shaders::visibility_bvh4_near_spirv;
    case Kernel::kBvh4Slots:
      return shaders::visibility_bvh4_slots_spirv;
    case Kernel::kBvh4Push:
      return shaders::visibility_bvh4_push_spirv;
    case Kernel::kBvh4Subgroup:
      return shaders::visibility_bvh4_subgroup_spirv;
    case Kernel::kBvh4Subgroup2:
      return shaders::visibility_bvh4_subgroup2_spirv;
    case Kernel::kFloat:
      break;
  }
  return shaders::visibility_spirv;
}

class VisibilityTest : public ::testing::TestWithParam<Kernel> {
 protected:
  void SetUp() override {
    if (GetParam() == Kernel::kFloat64 && !ctx_.shader_float64())
      GTEST_SKIP() << "device lacks shaderFloat64";
    if (SubgroupKernel(GetParam()) && !HasEightLaneSubgroups(ctx_))
      GTEST_SKIP() << "device lacks 8-lane subgroups with ballot and shuffle";
    ComputePipelineDesc desc;
    desc.name = GetParam() == Kernel::kFloat64 ? "visibility_f64" : "visibility";
    desc.spirv = KernelSpirv(GetParam());
    desc.texel_buffer_mask = TexelKernel(GetParam()) ? 0b111u : 0u;
    desc.storage_buffer_count = 5;
    desc.push_constant_bytes = sizeof(VisibilityParams);
    pipeline_ = std::make_unique<ComputePipeline>(ctx_, desc);
  }
  void TearDown() override { EXPECT_EQ(ctx_.validation_error_count(), 0u); }

  // Tests `segments` against each chunk in turn, OR-accumulating into flags that start as
  // `initial` (zeros when empty). Returns the flags.
  std::vector<std::uint32_t> Run(const std::vector<const GeometryChunk*>& chunks,
                                 std::span<const ShadowSegment> segments,
                                 std::vector<std::uint32_t> initial = {},
                                 float end_epsilon = layout::kShadowEndEpsilon) {
    Uploader up(ctx_, budget_);
    std::vector<SemaphoreWait> waits;
    std::vector<DeviceChunk> device;
    for (const GeometryChunk* c : chunks)
      device.push_back(UploadChunk(ctx_, budget_, up, *c, waits, WideKernel(GetParam())));
    Buffer segs(ctx_, budget_, segments.size_bytes(), BufferKind::kStorage, "segments");
    Buffer flags(ctx_, budget_, segments.size() * 4, BufferKind::kStorage, "occlusion");
    waits.push_back(up.WaitFor(up.Upload(segs, 0, segments)));
    if (initial.empty()) initial.assign(segments.size(), 0u);
    waits.push_back(up.WaitFor(up.Upload(flags, 0, std::span<const std::uint32_t>(initial))));
    ComputeBatch batch(ctx_);
    const WorkgroupGrid grid = MakeWorkgroupGrid(ctx_, segments.size(), layout::kVisibilityLocalSize);
    for (const DeviceChunk& d : device) {
      VisibilityParams params{};
      params.segment_count = std::uint32_t(segments.size());
      params.node_count = d.node_count;
      params.group_count = grid.group_count;
      params.group_multiplier = grid.multiplier;
      params.end_epsilon = end_epsilon;
      const bool texel = TexelKernel(GetParam());
      const BufferBinding bindings[] = {
          texel ? BufferBinding(d.nodes, d.node_view) : BufferBinding(d.nodes),
          texel ? BufferBinding(d.refs, d.ref_view) : BufferBinding(d.refs),
          texel ? BufferBinding(d.triangles, d.triangle_view) : BufferBinding(d.triangles), segs, flags};
      batch.Dispatch(*pipeline_, bindings, params, grid);
      batch.ComputeBarrier();  // the next chunk reads the flags this one wrote
    }
    batch.SubmitAndWait(waits);
    std::vector<std::uint32_t> out(segments.size());
    ReadBuffer(ctx_, budget_, flags, 0, std::span<std::uint32_t>(out));
    return out;
  }

  VulkanContext ctx_;
  DeviceBudget budget_;
  std::unique_ptr<ComputePipeline> pipeline_;
};

std::vector<ShadowSegment> RandomSegments(std::mt19937& rng, int count) {
  std::uniform_real_distribution<double> u(-1.3, 1.3);
  std::vector<ShadowSegment> out;
  for (int i = 0; i < count; ++i)
    out.push_back(MakeSegment({u(rng), u(rng), u(rng)}, {u(rng), u(rng), u(rng)}));
  return out;
}

const double kTmax = double(1.0f - layout::kShadowEndEpsilon);  // what the kernel computes in float

TEST_P(VisibilityTest, RandomTrianglesMatchDoublePrecisionBruteForce) {
  std::mt19937 rng(20131113);
  const auto triangles = RandomTriangles(rng, 300);
  const GeometryChunk median = MedianSplitBuilder::Build(triangles, 4);
  const GeometryChunk one_leaf = MedianSplitBuilder::BuildOneLeaf(triangles);
  ASSERT_GT(median.nodes.size(), 60u);
  ASSERT_LE(MedianSplitBuilder::Depth(median), layout::kBvhStackSize);
  const auto segments = RandomSegments(rng, 4001);  // not a multiple of 64: a partial group

  int generic = 0, occluded = 0, generic_mismatches = 0, grazing_mismatches = 0;
  const auto gpu_median = Run({&median}, segments);
  const auto gpu_leaf = Run({&one_leaf}, segments);
  for (std::size_t i = 0; i < segments.size(); ++i) {
    const ReferenceResult ref = ReferenceSegment(triangles, segments[i], kTmax);
    EXPECT_EQ(gpu_median[i] & layout::kOcclusionTraversalFailed, 0u);
    occluded += ref.occluded;
    for (std::uint32_t flag : {gpu_median[i], gpu_leaf[i]}) {
      const bool mismatch = (flag != 0) != ref.occluded;
      if (ref.grazing)
        grazing_mismatches += mismatch;
      else
        generic_mismatches += mismatch;
    }
    generic += !ref.grazing;
  }
  EXPECT_EQ(generic_mismatches, 0);
  // The test means something: most segments are generic, and both outcomes are common.
  EXPECT_GT(generic, 3900);
  EXPECT_GT(occluded, 800);
  EXPECT_LT(occluded, 3200);
  EXPECT_LE(grazing_mismatches, 2);
  RecordProperty("occluded", occluded);
  RecordProperty("grazing_segments", int(segments.size()) - generic);
}

// A closed cube (12 triangles, two per face) under a rotation, scale and translation, so the
// vertices are arbitrary floats. Every segment from inside to outside must be occluded, also
// when it passes (within rounding) through an edge, a face diagonal or a vertex: a crack in the
// triangle test would let some of these through.
struct Cube {
  std::array<std::array<float, 3>, 8> v;
  std::vector<Triangle> triangles;
  Vec3 center;

  // `axis_aligned`: no rotation, so every face triangle has a flat bounding box whose
  // boundary the edge-grazing rays touch (exercises the conservative slab test).
  explicit Cube(std::mt19937& rng, bool axis_aligned = false) {
    std::uniform_real_distribution<double> angle(0.0, 6.283185307179586), shift(-3.0, 3.0);
    const double a = axis_aligned ? 0.0 : angle(rng), b = axis_aligned ? 0.0 : angle(rng),
                 c = axis_aligned ? 0.0 : angle(rng);
    // Rotation from three Euler angles.
    const double ca = std::cos(a), sa = std::sin(a), cb = std::cos(b), sb = std::sin(b), cc = std::cos(c),
                 sc = std::sin(c);
    const double r[3][3] = {{cb * cc, -cb * sc, sb},
                            {sa * sb * cc + ca * sc, -sa * sb * sc + ca * cc, -sa * cb},
                            {-ca * sb * cc + sa * sc, ca * sb * sc + sa * cc, ca * cb}};
    const double scale = 1.7;
    center = {shift(rng), shift(rng), shift(rng)};
    for (int i = 0; i < 8; ++i) {
      const double local[3] = {(i & 1) ? 1.0 : -1.0, (i & 2) ? 1.0 : -1.0, (i & 4) ? 1.0 : -1.0};
      for (int k = 0; k < 3; ++k)
        v[i][k] = float(center[k] + scale * (r[k][0] * local[0] + r[k][1] * local[1] + r[k][2] * local[2]));
    }
    // Faces as vertex quads (a, b, c, d) split along a-c.
    const int faces[6][4] = {{0, 1, 3, 2}, {4, 6, 7, 5}, {0, 4, 5, 1},
                             {2, 3, 7, 6}, {0, 2, 6, 4}, {1, 5, 7, 3}};
    std::uint32_t id = 0;
    for (const auto& f : faces) {
      triangles.push_back(MakeTriangle(v[f[0]], v[f[1]], v[f[2]], id++));
      triangles.push_back(MakeTriangle(v[f[0]], v[f[2]], v[f[3]], id++));
    }
  }
  Vec3 Vertex(int i) const { return {v[i][0], v[i][1], v[i][2]}; }
  // The undirected edges of the triangulation: 12 cube edges and 6 face diagonals.
  std::vector<std::pair<int, int>> Edges() const {
    std::vector<std::pair<int, int>> out;
    for (const Triangle& t : triangles) {
      int idx[3];
      const float* verts[3] = {t.v0, t.v1, t.v2};
      for (int k = 0; k < 3; ++k)
        for (int i = 0; i < 8; ++i)
          if (v[i][0] == verts[k][0] && v[i][1] == verts[k][1] && v[i][2] == verts[k][2]) idx[k] = i;
      for (int k = 0; k < 3; ++k) {
        auto e = std::minmax(idx[k], idx[(k + 1) % 3]);
        if (std::find(out.begin(), out.end(), std::pair<int, int>(e)) == out.end()) out.emplace_back(e);
      }
    }
    return out;
  }
  // A point strictly inside: a random convex combination of the vertices, pulled to the center.
  Vec3 Interior(std::mt19937& rng) const {
    std::uniform_real_distribution<double> u(0.05, 1.0);
    double w[8], sum = 0;
    for (double& x : w) sum += (x = u(rng));
    Vec3 p{0, 0, 0};
    for (int i = 0; i < 8; ++i)
      for (int k = 0; k < 3; ++k) p[k] += w[i] / sum * v[i][k];
    for (int k = 0; k < 3; ++k) p[k] = center[k] + 0.8 * (p[k] - center[k]);
    return p;
  }
};

TEST_P(VisibilityTest, ClosedCubeIsWatertightThroughEdgesAndVertices) {
  std::mt19937 rng(7);
  std::vector<ShadowSegment> segments;
  std::vector<GeometryChunk> chunks;
  std::vector<std::vector<ShadowSegment>> per_cube;
  for (int cube_index = 0; cube_index < 4; ++cube_index) {
    const bool axis_aligned = cube_index == 3;
    Cube cube(rng, axis_aligned);
    const auto edges = cube.Edges();
    ASSERT_EQ(edges.size(), 18u);
    std::vector<ShadowSegment> segs;
    std::uniform_real_distribution<double> s01(0.0, 1.0);
    for (const auto& [a, b] : edges) {
      for (int i = 0; i < 60; ++i) {
        const Vec3 p = cube.Interior(rng);
        const double s = i < 2 ? double(i) : s01(rng);  // include the two vertices themselves
        Vec3 target;
        for (int k = 0; k < 3; ++k) target[k] = cube.v[a][k] + s * (double(cube.v[b][k]) - cube.v[a][k]);
        Vec3 q;
        for (int k = 0; k < 3; ++k) q[k] = p[k] + 2.5 * (target[k] - p[k]);  // well outside
        segs.push_back(MakeSegment(p, q));
      }
    }
    per_cube.push_back(segs);
    chunks.push_back(MedianSplitBuilder::Build(cube.triangles, axis_aligned ? 1 : 2));
  }
  for (std::size_t c = 0; c < chunks.size(); ++c) {
    const auto flags = Run({&chunks[c]}, per_cube[c]);
    int escaped = 0;
    for (std::uint32_t f : flags) escaped += f == 0;
    EXPECT_EQ(escaped, 0) << "cube " << c << ": segments through edges/vertices slipped through a crack";
  }
}

TEST_P(VisibilityTest, SurfaceOffsetsAvoidSelfIntersection) {
  std::mt19937 rng(11);
  Cube cube(rng);
  const GeometryChunk chunk = MedianSplitBuilder::Build(cube.triangles, 2);
  std::uniform_real_distribution<double> u01(0.02, 0.98);
  // A point on triangle t (float-rounded, so it lies on either side of the plane) and its normal.
  auto on_surface = [&](int t, Vec3& p, Vec3& n) {
    const Triangle& tri = cube.triangles[std::size_t(t)];
    double b0 = u01(rng), b1 = u01(rng);
    if (b0 + b1 > 1.0) b0 = 1.0 - b0, b1 = 1.0 - b1;
    const Vec3 a = V(tri.v0), e1 = Sub(V(tri.v1), a), e2 = Sub(V(tri.v2), a);
    for (int k = 0; k < 3; ++k) p[k] = double(float(a[k] + b0 * e1[k] + b1 * e2[k]));
    n = Cross(e1, e2);
    const double len = std::sqrt(Dot(n, n));
    for (double& x : n) x = (t % 3 == 0 ? -1.0 : 1.0) * x / len;  // either orientation works
  };
  std::vector<ShadowSegment> segs;
  for (int i = 0; i < 1500; ++i) {
    Vec3 p, np, q, nq;
    const int t0 = int(rng() % 12);
    on_surface(t0, p, np);
    if (i % 3 == 0) {  // surface -> interior point
      segs.push_back(MakeSegment(p, cube.Interior(rng), np));
    } else if (i % 3 == 1) {  // surface -> a light on another face, both ends offset
      int t1 = int(rng() % 12);
      while (t1 / 2 == t0 / 2) t1 = int(rng() % 12);
      on_surface(t1, q, nq);
      segs.push_back(MakeSegment(p, q, np, nq));
    } else {  // interior -> a light on a face
      segs.push_back(MakeSegment(cube.Interior(rng), p, {0, 0, 0}, np));
    }
  }
  // Leaving through its own face: the origin is offset outward, nothing blocks.
  for (int i = 0; i < 300; ++i) {
    Vec3 p, n;
    on_surface(int(rng() % 12), p, n);
    const Vec3 out_dir = Sub(p, cube.center);
    Vec3 q;
    for (int k = 0; k < 3; ++k) q[k] = p[k] + 3.0 * out_dir[k];
    segs.push_back(MakeSegment(p, q, n));
  }
  // No relative shortening at the light end: the offsets alone must keep both end surfaces out.
  const auto flags = Run({&chunk}, segs, {}, 0.0f);
  int blocked = 0;
  for (std::uint32_t f : flags) blocked += f != 0;
  EXPECT_EQ(blocked, 0) << "a surface blocked a shadow ray that starts or ends on it";
  // Control: without the normals (no offsets) the same segments do hit their own surfaces.
  std::vector<ShadowSegment> bare = segs;
  for (auto& s : bare)
    for (int k = 0; k < 3; ++k) s.origin_normal[k] = s.end_normal[k] = 0.0f;
  const auto bare_flags = Run({&chunk}, bare, {}, 0.0f);
  int bare_blocked = 0;
  for (std::uint32_t f : bare_flags) bare_blocked += f != 0;
  EXPECT_GT(bare_blocked, 100) << "the control should self-intersect";
}

TEST_P(VisibilityTest, OcclusionAccumulatesOverChunksAsAndOfVisibility) {
  std::mt19937 rng(99);
  const auto all = RandomTriangles(rng, 400);
  const std::vector<Triangle> first(all.begin(), all.begin() + 200), second(all.begin() + 200, all.end());
  const GeometryChunk a = MedianSplitBuilder::Build(first, 4), b = MedianSplitBuilder::Build(second, 3);
  const GeometryChunk empty;  // no nodes: tests nothing, changes nothing
  const auto segments = RandomSegments(rng, 3000);

  // A few segments start out occluded (by an earlier block): they must stay so.
  std::vector<std::uint32_t> initial(segments.size(), 0u);
  for (std::size_t i = 0; i < initial.size(); i += 37) initial[i] = layout::kOccluded;

  const auto only_a = Run({&a}, segments);
  const auto both = Run({&a, &empty, &b}, segments, initial);
  int mismatches = 0, grazing = 0, occluded_by_b_only = 0, forced_kept = 0;
  for (std::size_t i = 0; i < segments.size(); ++i) {
    const ReferenceResult ra = ReferenceSegment(first, segments[i], kTmax);
    const ReferenceResult rb = ReferenceSegment(second, segments[i], kTmax);
    if (ra.grazing || rb.grazing) {
      ++grazing;
      continue;
    }
    mismatches += (only_a[i] != 0) != ra.occluded;
    const bool expected = ra.occluded || rb.occluded || initial[i] != 0;
    mismatches += (both[i] != 0) != expected;
    occluded_by_b_only += rb.occluded && !ra.occluded;
    forced_kept += initial[i] != 0 && !ra.occluded && !rb.occluded && both[i] != 0;
  }
  EXPECT_EQ(mismatches, 0);
  EXPECT_LT(grazing, 60);
  EXPECT_GT(occluded_by_b_only, 100) << "the second chunk must matter";
  EXPECT_GT(forced_kept, 10) << "existing occlusion flags must survive";
}

INSTANTIATE_TEST_SUITE_P(Precision, VisibilityTest,
                         ::testing::Values(Kernel::kFloat, Kernel::kFloat64, Kernel::kTexel, Kernel::kBvh4,
                                           Kernel::kBvh4Near, Kernel::kBvh4Slots, Kernel::kBvh4Push,
                                           Kernel::kBvh4Subgroup, Kernel::kBvh4Subgroup2),
                         [](const auto& param_info) {
                           switch (param_info.param) {
                             case Kernel::kFloat64:
                               return "Float64Fallback";
                             case Kernel::kTexel:
                               return "TexelBuffers";
                             case Kernel::kBvh4:
                               return "Bvh4";
                             case Kernel::kBvh4Near:
                               return "Bvh4NearestFirst";
                             case Kernel::kBvh4Slots:
                               return "Bvh4LeafLoopPerSlot";
                             case Kernel::kBvh4Push:
                               return "Bvh4BranchFreePush";
                             case Kernel::kBvh4Subgroup:
                               return "Bvh4Subgroup";
                             case Kernel::kBvh4Subgroup2:
                               return "Bvh4SubgroupTwoRays";
                             case Kernel::kFloat:
                               break;
                           }
                           return "Float";
                         });

// The whole path — staged uploads on the transfer queue ordered by a timeline semaphore,
// dispatches, fill, readback — under VK_LAYER_KHRONOS_validation with synchronization
// validation: zero errors.
TEST(VisibilityValidationTest, NoValidationErrors) {
  VulkanContextOptions options;
  options.validation = true;
  VulkanContext ctx(options);
  ASSERT_TRUE(ctx.validation_enabled());
  {
    DeviceBudget budget(64u << 20);
    std::mt19937 rng(5);
    const auto triangles = RandomTriangles(rng, 100);
    const GeometryChunk chunk = MedianSplitBuilder::Build(triangles, 4);
    const auto segments = RandomSegments(rng, 500);
    ComputePipelineDesc desc{"visibility", shaders::visibility_spirv, 5, sizeof(VisibilityParams), {}};
    ComputePipeline pipeline(ctx, desc);
    Uploader up(ctx, budget, 8192, /*force_staging=*/true);
    std::vector<SemaphoreWait> waits;
    DeviceChunk d = UploadChunk(ctx, budget, up, chunk, waits);
    Buffer segs(ctx, budget, segments.size() * sizeof(ShadowSegment), BufferKind::kStorage, "segments");
    Buffer flags(ctx, budget, segments.size() * 4, BufferKind::kStorage, "occlusion");
    waits.push_back(up.WaitFor(up.Upload(segs, 0, std::span<const ShadowSegment>(segments))));
    ComputeBatch batch(ctx);
    batch.Fill(flags, 0u);
    const WorkgroupGrid grid = MakeWorkgroupGrid(ctx, segments.size(), layout::kVisibilityLocalSize);
    VisibilityParams params{
        std::uint32_t(segments.size()), d.node_count, 0, 0, 0, grid.group_count, grid.multiplier,
        layout::kShadowEndEpsilon};
    const BufferBinding bindings[] = {d.nodes, d.refs, d.triangles, segs, flags};
    batch.Dispatch(pipeline, bindings, params, grid);
    batch.ComputeBarrier();
    batch.Dispatch(pipeline, bindings, params, grid);  // a second block over the same flags
    batch.SubmitAndWait(waits);
    std::vector<std::uint32_t> out(segments.size());
    ReadBuffer(ctx, budget, flags, 0, std::span<std::uint32_t>(out), /*force_staging=*/true);
    int mismatches = 0;
    for (std::size_t i = 0; i < segments.size(); ++i) {
      const ReferenceResult r = ReferenceSegment(triangles, segments[i], kTmax);
      if (!r.grazing) mismatches += (out[i] != 0) != r.occluded;
    }
    EXPECT_EQ(mismatches, 0);
    EXPECT_GT(budget.peak_bytes(), 0u);
    EXPECT_LE(budget.peak_bytes(), 64u << 20);
  }
  EXPECT_EQ(ctx.validation_error_count(), 0u);
}

// Buffers of several chunks packed into one mesh block: the push-constant bases select a chunk
// without rebinding at an aligned offset.
TEST(VisibilityBlockTest, BasesSelectChunksInsideOneBlock) {
  VulkanContext ctx;
  DeviceBudget budget;
  std::mt19937 rng(31);
  const auto tris_a = RandomTriangles(rng, 150), tris_b = RandomTriangles(rng, 170);
  const GeometryChunk a = MedianSplitBuilder::Build(tris_a, 4), b = MedianSplitBuilder::Build(tris_b, 4);
  std::vector<BvhNode> nodes = a.nodes;
  nodes.insert(nodes.end(), b.nodes.begin(), b.nodes.end());
  std::vector<std::uint32_t> refs = a.refs;
  refs.insert(refs.end(), b.refs.begin(), b.refs.end());
  std::vector<Triangle> tris = a.triangles;
  tris.insert(tris.end(), b.triangles.begin(), b.triangles.end());
  const auto segments = RandomSegments(rng, 2000);

  ComputePipelineDesc desc{"visibility", shaders::visibility_spirv, 5, sizeof(VisibilityParams), {}};
  ComputePipeline pipeline(ctx, desc);
  Uploader up(ctx, budget);
  Buffer bn(ctx, budget, nodes.size() * sizeof(BvhNode), BufferKind::kStorage, "block nodes");
  Buffer br(ctx, budget, refs.size() * 4, BufferKind::kStorage, "block refs");
  Buffer bt(ctx, budget, tris.size() * sizeof(Triangle), BufferKind::kStorage, "block triangles");
  Buffer segs(ctx, budget, segments.size() * sizeof(ShadowSegment), BufferKind::kStorage, "segments");
  Buffer flags(ctx, budget, segments.size() * 4, BufferKind::kStorage, "occlusion");
  std::vector<SemaphoreWait> waits = {
      up.WaitFor(up.Upload(bn, 0, std::span<const BvhNode>(nodes))),
      up.WaitFor(up.Upload(br, 0, std::span<const std::uint32_t>(refs))),
      up.WaitFor(up.Upload(bt, 0, std::span<const Triangle>(tris))),
      up.WaitFor(up.Upload(segs, 0, std::span<const ShadowSegment>(segments)))};
  ComputeBatch batch(ctx);
  batch.Fill(flags, 0u);
  const WorkgroupGrid grid = MakeWorkgroupGrid(ctx, segments.size(), layout::kVisibilityLocalSize);
  const BufferBinding bindings[] = {bn, br, bt, segs, flags};
  // Only chunk b: node/ref/triangle bases past chunk a.
  VisibilityParams params{std::uint32_t(segments.size()),
                          std::uint32_t(b.nodes.size()),
                          std::uint32_t(a.nodes.size()),
                          std::uint32_t(a.refs.size()),
                          std::uint32_t(a.triangles.size()),
                          grid.group_count,
                          grid.multiplier,
                          layout::kShadowEndEpsilon};
  batch.Dispatch(pipeline, bindings, params, grid);
  batch.SubmitAndWait(waits);
  std::vector<std::uint32_t> out(segments.size());
  ReadBuffer(ctx, budget, flags, 0, std::span<std::uint32_t>(out));
  int mismatches = 0, occluded = 0;
  for (std::size_t i = 0; i < segments.size(); ++i) {
    const ReferenceResult r = ReferenceSegment(tris_b, segments[i], kTmax);
    if (r.grazing) continue;
    mismatches += (out[i] != 0) != r.occluded;
    occluded += r.occluded;
  }
  EXPECT_EQ(mismatches, 0);
  EXPECT_GT(occluded, 200);

  // A corrupt BVH (a child index past the chunk) is reported, not read out of bounds.
  std::vector<BvhNode> broken = a.nodes;
  broken[0].count[0] = 0;
  broken[0].child[0] = 100000;
  Buffer bad(ctx, budget, broken.size() * sizeof(BvhNode), BufferKind::kStorage, "broken nodes");
  SemaphoreWait w = up.WaitFor(up.Upload(bad, 0, std::span<const BvhNode>(broken)));
  batch.Fill(flags, 0u);
  VisibilityParams p2{std::uint32_t(segments.size()),
                      std::uint32_t(broken.size()),
                      0,
                      0,
                      0,
                      grid.group_count,
                      grid.multiplier,
                      layout::kShadowEndEpsilon};
  const BufferBinding bad_bindings[] = {bad, br, bt, segs, flags};
  batch.Dispatch(pipeline, bad_bindings, p2, grid);
  batch.SubmitAndWait({&w, 1});
  ReadBuffer(ctx, budget, flags, 0, std::span<std::uint32_t>(out));
  int failed = 0;
  for (std::uint32_t f : out) failed += (f & layout::kOcclusionTraversalFailed) != 0;
  EXPECT_GT(failed, 0);
  EXPECT_EQ(ctx.validation_error_count(), 0u);
}

// The 4-wide BVH answers exactly as the binary one it was collapsed from, ray for ray (also at
// grazing segments: both reach every leaf whose box the segment crosses and run the same
// triangle test), in either child order; a corrupt 4-wide node is reported, not followed.
TEST(VisibilityBvh4Test, AnswersAsTheBinaryBvhOnRandomSegments) {
  VulkanContext ctx;
  DeviceBudget budget;
  std::mt19937 rng(4004);
  auto pipeline = [&](Kernel k) {
    ComputePipelineDesc desc{"visibility", KernelSpirv(k), 5, sizeof(VisibilityParams), {}};
    desc.texel_buffer_mask = 0b111u;
    return std::make_unique<ComputePipeline>(ctx, desc);
  };
  const auto binary = pipeline(Kernel::kTexel), wide = pipeline(Kernel::kBvh4),
             near = pipeline(Kernel::kBvh4Near), push = pipeline(Kernel::kBvh4Push);
  // Segments among the triangles, many grazing them: short ones and long ones.
  auto run = [&](const ComputePipeline& p, const DeviceChunk& d, const Buffer& segs, std::size_t n) {
    Buffer flags(ctx, budget, n * 4, BufferKind::kStorage, "occlusion");
    ComputeBatch batch(ctx);
    batch.Fill(flags, 0u);
    const WorkgroupGrid grid = MakeWorkgroupGrid(ctx, n, layout::kVisibilityLocalSize);
    VisibilityParams params{
        std::uint32_t(n),         d.node_count, 0, 0, 0, grid.group_count, grid.multiplier,
        layout::kShadowEndEpsilon};
    const BufferBinding bindings[] = {BufferBinding(d.nodes, d.node_view), BufferBinding(d.refs, d.ref_view),
                                      BufferBinding(d.triangles, d.triangle_view), segs, flags};
    batch.Dispatch(p, bindings, params, grid);
    batch.SubmitAndWait();
    std::vector<std::uint32_t> out(n);
    ReadBuffer(ctx, budget, flags, 0, std::span<std::uint32_t>(out));
    return out;
  };
  int occluded = 0, failed = 0, differ = 0, total = 0;
  for (std::uint32_t leaf_size : {1u, 2u, 3u, 4u}) {
    const auto triangles = RandomTriangles(rng, 200 + 50 * int(leaf_size));
    const GeometryChunk chunk = MedianSplitBuilder::Build(triangles, leaf_size);
    const auto segments = RandomSegments(rng, 3000);
    Uploader up(ctx, budget);
    std::vector<SemaphoreWait> waits;
    const DeviceChunk d2 = UploadChunk(ctx, budget, up, chunk, waits, false);
    const DeviceChunk d4 = UploadChunk(ctx, budget, up, chunk, waits, true);
    EXPECT_LE(d4.node_count, (d2.node_count + 1) / 2);
    Buffer segs(ctx, budget, segments.size() * sizeof(ShadowSegment), BufferKind::kStorage, "segments");
    waits.push_back(up.WaitFor(up.Upload(segs, 0, std::span<const ShadowSegment>(segments))));
    ComputeBatch sync(ctx);
    sync.SubmitAndWait(waits);
    const auto a = run(*binary, d2, segs, segments.size());
    const auto b = run(*wide, d4, segs, segments.size());
    const auto c = run(*near, d4, segs, segments.size());
    const auto e = run(*push, d4, segs, segments.size());
    for (std::size_t i = 0; i < segments.size(); ++i) {
      differ += (a[i] != b[i]) + (a[i] != c[i]) + (a[i] != e[i]);
      occluded += a[i] == layout::kOccluded;
      failed += (a[i] | b[i] | c[i] | e[i]) & layout::kOcclusionTraversalFailed ? 1 : 0;
    }
    total += int(segments.size());
  }
  EXPECT_EQ(differ, 0);
  EXPECT_EQ(failed, 0);
  EXPECT_GT(occluded, total / 5) << "both outcomes must be common";
  EXPECT_LT(occluded, total * 4 / 5);

  // A child index past the chunk in the 4-wide root: reported as a failed traversal.
  const auto triangles = RandomTriangles(rng, 120);
  const GeometryChunk chunk = MedianSplitBuilder::Build(triangles, 4);
  std::vector<layout::Bvh4Node> broken = CollapseToBvh4(chunk.nodes, "test chunk");
  for (int k = 0; k < 4; ++k)
    if (broken[0].count[k] == 0 && broken[0].child[k] != layout::kInvalidIndex) broken[0].child[k] = 100000;
  Uploader up(ctx, budget);
  std::vector<SemaphoreWait> waits;
  DeviceChunk d = UploadChunk(ctx, budget, up, chunk, waits, false);
  d.node_view = BufferView();  // before its buffer goes
  d.nodes = Buffer(ctx, budget, broken.size() * sizeof(layout::Bvh4Node), BufferKind::kStorage, "broken");
  waits.push_back(up.WaitFor(up.Upload(d.nodes, 0, std::span<const layout::Bvh4Node>(broken))));
  d.node_view = BufferView(ctx, d.nodes, VK_FORMAT_R32G32B32A32_UINT, 16);
  d.node_count = std::uint32_t(broken.size());
  const auto segments = RandomSegments(rng, 1000);
  Buffer segs(ctx, budget, segments.size() * sizeof(ShadowSegment), BufferKind::kStorage, "segments");
  waits.push_back(up.WaitFor(up.Upload(segs, 0, std::span<const ShadowSegment>(segments))));
  ComputeBatch sync(ctx);
  sync.SubmitAndWait(waits);
  int reported = 0;
  for (std::uint32_t f : run(*wide, d, segs, segments.size()))
    reported += (f & layout::kOcclusionTraversalFailed) != 0;
  EXPECT_GT(reported, 100);
  EXPECT_EQ(ctx.validation_error_count(), 0u);
}

// The subgroup-cooperative traversal (one ray, or two, at a time across the subgroup's lanes)
// answers exactly as the per-lane 4-wide one, flag for flag, with lanes that have no segment
// (already occluded, past the end) anywhere in a subgroup and leaves of up to 8 triangles split
// over the lanes; a corrupt node is reported, not followed.
TEST(VisibilitySubgroupTest, AnswersAsThePerLaneTraversal) {
  VulkanContext ctx;
  if (!HasEightLaneSubgroups(ctx)) GTEST_SKIP() << "device lacks 8-lane subgroups with ballot and shuffle";
  DeviceBudget budget;
  std::mt19937 rng(1608);
  auto pipeline = [&](Kernel k) {
    ComputePipelineDesc desc{"visibility", KernelSpirv(k), 5, sizeof(VisibilityParams), {}};
    desc.texel_buffer_mask = 0b111u;
    return std::make_unique<ComputePipeline>(ctx, desc);
  };
  const auto lane = pipeline(Kernel::kBvh4), one = pipeline(Kernel::kBvh4Subgroup),
             two = pipeline(Kernel::kBvh4Subgroup2), slots = pipeline(Kernel::kBvh4Slots);
  auto run = [&](const ComputePipeline& p, const DeviceChunk& d, const Buffer& segs,
                 const std::vector<std::uint32_t>& initial) {
    const std::size_t n = initial.size();
    Uploader up(ctx, budget);
    Buffer flags(ctx, budget, n * 4, BufferKind::kStorage, "occlusion");
    const SemaphoreWait w = up.WaitFor(up.Upload(flags, 0, std::span<const std::uint32_t>(initial)));
    ComputeBatch batch(ctx);
    const WorkgroupGrid grid = MakeWorkgroupGrid(ctx, n, layout::kVisibilityLocalSize);
    VisibilityParams params{
        std::uint32_t(n),         d.node_count, 0, 0, 0, grid.group_count, grid.multiplier,
        layout::kShadowEndEpsilon};
    const BufferBinding bindings[] = {BufferBinding(d.nodes, d.node_view), BufferBinding(d.refs, d.ref_view),
                                      BufferBinding(d.triangles, d.triangle_view), segs, flags};
    batch.Dispatch(p, bindings, params, grid);
    batch.SubmitAndWait({&w, 1});
    std::vector<std::uint32_t> out(n);
    ReadBuffer(ctx, budget, flags, 0, std::span<std::uint32_t>(out));
    return out;
  };
  int occluded = 0, differ = 0, failed = 0, total = 0, skipped_lanes = 0;
  for (std::uint32_t leaf_size : {1u, 3u, 5u, 8u}) {
    const auto triangles = RandomTriangles(rng, 150 + 60 * int(leaf_size));
    const GeometryChunk chunk = MedianSplitBuilder::Build(triangles, leaf_size);
    const auto segments = RandomSegments(rng, 2999);  // a partial subgroup at the end
    // Some lanes start occluded (an earlier chunk): they trace nothing and keep their flag.
    std::vector<std::uint32_t> initial(segments.size(), 0u);
    for (std::size_t i = 0; i < initial.size(); ++i)
      if (rng() % 5 == 0) initial[i] = layout::kOccluded, ++skipped_lanes;
    Uploader up(ctx, budget);
    std::vector<SemaphoreWait> waits;
    const DeviceChunk d4 = UploadChunk(ctx, budget, up, chunk, waits, true);
    Buffer segs(ctx, budget, segments.size() * sizeof(ShadowSegment), BufferKind::kStorage, "segments");
    waits.push_back(up.WaitFor(up.Upload(segs, 0, std::span<const ShadowSegment>(segments))));
    ComputeBatch sync(ctx);
    sync.SubmitAndWait(waits);
    const auto a = run(*lane, d4, segs, initial);
    const auto b = run(*one, d4, segs, initial);
    const auto c = run(*two, d4, segs, initial);
    const auto f = run(*slots, d4, segs, initial);
    for (std::size_t i = 0; i < segments.size(); ++i) {
      differ += (a[i] != b[i]) + (a[i] != c[i]) + (a[i] != f[i]);
      occluded += initial[i] == 0 && a[i] == layout::kOccluded;
      failed += (a[i] | b[i] | c[i] | f[i]) & layout::kOcclusionTraversalFailed ? 1 : 0;
    }
    total += int(segments.size());
  }
  EXPECT_EQ(differ, 0);
  EXPECT_EQ(failed, 0);
  EXPECT_GT(skipped_lanes, total / 8);
  EXPECT_GT(occluded, total / 5) << "both outcomes must be common";
  EXPECT_LT(occluded, total * 3 / 5);

  // A child index past the chunk in the 4-wide root: reported as a failed traversal.
  const auto triangles = RandomTriangles(rng, 120);
  const GeometryChunk chunk = MedianSplitBuilder::Build(triangles, 4);
  std::vector<layout::Bvh4Node> broken = CollapseToBvh4(chunk.nodes, "test chunk");
  for (int k = 0; k < 4; ++k)
    if (broken[0].count[k] == 0 && broken[0].child[k] != layout::kInvalidIndex) broken[0].child[k] = 100000;
  Uploader up(ctx, budget);
  std::vector<SemaphoreWait> waits;
  DeviceChunk d = UploadChunk(ctx, budget, up, chunk, waits, false);
  d.node_view = BufferView();  // before its buffer goes
  d.nodes = Buffer(ctx, budget, broken.size() * sizeof(layout::Bvh4Node), BufferKind::kStorage, "broken");
  waits.push_back(up.WaitFor(up.Upload(d.nodes, 0, std::span<const layout::Bvh4Node>(broken))));
  d.node_view = BufferView(ctx, d.nodes, VK_FORMAT_R32G32B32A32_UINT, 16);
  d.node_count = std::uint32_t(broken.size());
  const auto segments = RandomSegments(rng, 1000);
  Buffer segs(ctx, budget, segments.size() * sizeof(ShadowSegment), BufferKind::kStorage, "segments");
  waits.push_back(up.WaitFor(up.Upload(segs, 0, std::span<const ShadowSegment>(segments))));
  ComputeBatch sync(ctx);
  sync.SubmitAndWait(waits);
  for (const ComputePipeline* p : {one.get(), two.get(), slots.get()}) {
    int reported = 0;
    for (std::uint32_t f : run(*p, d, segs, std::vector<std::uint32_t>(segments.size(), 0u)))
      reported += (f & layout::kOcclusionTraversalFailed) != 0;
    EXPECT_GT(reported, 100);
  }
  EXPECT_EQ(ctx.validation_error_count(), 0u);
}

}  // namespace
}  // namespace ooc::shade
