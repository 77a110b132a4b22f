// CONSTRUCTSBVH (Algorithm 1 of the paper, line 4; the SBVH of [Stich et al. 2009] that the
// paper's "Data Layout of Hierarchies" stores per chunk).
//
// Embree's rtcBuildBVH does the SAH search with spatial splits; this file supplies the
// callbacks: build nodes in Embree's thread-local allocator, an exact triangle splitter, and
// a final pass that flattens the build tree into layout::BvhNode (node 0 = root).
//
// The spatial-split threshold. Embree, as Stich et al., looks for a spatial split only where
// the two children of the best object split overlap by at least 5e-6 of the ROOT's surface
// area (SPATIAL_ASPLIT_AREA_THRESHOLD, and by 0.1 of the node's own). Embree's build of a whole
// scene takes the scene as that root; a chunk's build would take the chunk, 1/N of the scene,
// and then searches spatial splits at every level down to leaves of two triangles: ~90 calls
// of the splitter per triangle, 95 % of the build, for 0.1 % more references and an SAH cost
// within 0.01 % (bunny chunks, docs/bench-prep.md). ConstructSbvh's `split_reference` is the
// scene's box: one extra primitive, a point far outside the chunk (the "anchor"), makes the
// root's box as large as that reference, so each chunk gets the spatial splits Embree's own
// build of the whole scene would try there. The anchor is, as a rule, alone in one child of
// the root (it is far from every triangle), and that child is dropped: the chunk's tree is the
// other child. Where the SAH grouped a few triangles with it (a reference only a few times the
// chunk's), CreateLeaf leaves it out and the boxes of its ancestors are refitted.
#include "ooc/prep/geometry/sbvh.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <new>
#include <string>
#include <vector>

#include "ooc/format/error.h"

namespace ooc::prep {
namespace {

using layout::BvhNode;
using layout::kInvalidIndex;
using layout::Triangle;

// Build-tree nodes live in Embree's allocator until the flattening pass copies them out.
struct BuildNode {
  bool leaf;
};
struct BuildInner {
  BuildNode base;
  float lo[2][3];
  float hi[2][3];
  BuildNode* child[2];
};
struct BuildLeaf {
  BuildNode base;
  float lo[3], hi[3];
  std::uint32_t count;
  std::uint32_t prims[1];  // `count` entries (allocated past the struct)
};

struct BuildContext {
  const Triangle* triangles;
  std::uint32_t count;  // primIDs >= count are the anchor (not a triangle)
};

// ---- exact clipping ------------------------------------------------------------------------
// Embree calls the splitter for every bin boundary a reference spans, on every axis, at every
// level where it evaluates a spatial split: it dominates the build time, so it is written for
// speed (planes that do not cut are skipped, the split itself is one pass over the edges).

constexpr int kMaxPolygon = 16;  // a triangle clipped by the 6 box planes has at most 9 vertices

struct Point {
  double x[3];
};
struct Polygon {
  Point v[kMaxPolygon];
  int n = 0;
};

// Sutherland–Hodgman against one axis-aligned half-space: keeps x[axis] >= value (keep_above)
// or x[axis] <= value. Intersection points get exactly `value` on the axis.
void ClipPolygon(const Polygon& in, int axis, double value, bool keep_above, Polygon& out) {
  out.n = 0;
  for (int i = 0; i < in.n; ++i) {
    const Point& a = in.v[i];
    const Point& b = in.v[i + 1 == in.n ? 0 : i + 1];
    const bool ia = keep_above ? a.x[axis] >= value : a.x[axis] <= value;
    const bool ib = keep_above ? b.x[axis] >= value : b.x[axis] <= value;
    if (ia) out.v[out.n++] = a;
    if (ia != ib) {
      const double t = (value - a.x[axis]) / (b.x[axis] - a.x[axis]);
      Point& c = out.v[out.n++];
      for (int k = 0; k < 3; ++k) c.x[k] = a.x[k] + t * (b.x[k] - a.x[k]);
      c.x[axis] = value;
    }
  }
}

// The next float towards -inf / +inf (finite inputs; no libm call and no branch on the hot
// path): the float's bits mapped to integers in the order of the floats (+0 and -0 both to 0),
// stepped by one and mapped back. NextDown(±0) = -denorm_min, NextUp(±0) = +denorm_min.
std::int32_t OrderedBits(float f) {
  std::int32_t i;
  std::memcpy(&i, &f, 4);
  return i >= 0 ? i : std::int32_t(std::numeric_limits<std::int32_t>::min() - std::int64_t(i));
}
float FromOrderedBits(std::int32_t o) {
  const std::int32_t i =
      o >= 0 ? o : std::int32_t(std::numeric_limits<std::int32_t>::min() - std::int64_t(o));
  float f;
  std::memcpy(&f, &i, 4);
  return f;
}
float NextDown(float f) { return FromOrderedBits(OrderedBits(f) - 1); }
float NextUp(float f) { return FromOrderedBits(OrderedBits(f) + 1); }
// Outward rounding by one float step after rounding to nearest: conservative, at most 2 ulp
// loose, and free of the unpredictable branch an exact directed rounding needs.
float RoundDown(double d) { return NextDown(static_cast<float>(d)); }
float RoundUp(double d) { return NextUp(static_cast<float>(d)); }

void SetEmpty(Bounds3& b) { b = Bounds3{}; }

// Stores [lo, hi] rounded outward and intersected with `box` (which also undoes the extra
// step where a bound is a box face or the split plane); empty when that is empty.
void StoreBounds(const double lo[3], const double hi[3], const Bounds3& box, Bounds3& out) {
  for (int k = 0; k < 3; ++k) {
    out.lo[k] = std::max(RoundDown(lo[k]), box.lo[k]);
    out.hi[k] = std::min(RoundUp(hi[k]), box.hi[k]);
  }
  if (out.empty()) SetEmpty(out);
}

void SplitPrimitiveCallback(const RTCBuildPrimitive* prim, unsigned int dim, float pos, RTCBounds* left_o,
                            RTCBounds* right_o, void* user) {
  const auto* ctx = static_cast<const BuildContext*>(user);
  Bounds3 box, left, right;
  box.lo[0] = prim->lower_x, box.lo[1] = prim->lower_y, box.lo[2] = prim->lower_z;
  box.hi[0] = prim->upper_x, box.hi[1] = prim->upper_y, box.hi[2] = prim->upper_z;
  if (prim->primID >= ctx->count) {  // the anchor: split its box (a point: one side is empty)
    left = right = box;
    left.hi[dim] = std::min(left.hi[dim], pos);
    right.lo[dim] = std::max(right.lo[dim], pos);
    if (left.empty()) SetEmpty(left);
    if (right.empty()) SetEmpty(right);
  } else {
    SplitTriangleBox(ctx->triangles[prim->primID], box, int(dim), pos, left, right);
  }
  *left_o = RTCBounds{left.lo[0], left.lo[1], left.lo[2], 0.0f, left.hi[0], left.hi[1], left.hi[2], 0.0f};
  *right_o =
      RTCBounds{right.lo[0], right.lo[1], right.lo[2], 0.0f, right.hi[0], right.hi[1], right.hi[2], 0.0f};
}

// ---- build-tree callbacks (called concurrently from Embree's worker threads) --------------

void* Allocate(RTCThreadLocalAllocator alloc, std::size_t bytes) {
  void* p = rtcThreadLocalAlloc(alloc, bytes, 16);
  if (!p) throw std::bad_alloc();  // unwinds into rtcBuildBVH, which reports OUT_OF_MEMORY
  return p;
}

void* CreateNodeCallback(RTCThreadLocalAllocator alloc, unsigned int child_count, void*) {
  OOC_CHECK(child_count == 2);
  auto* node = static_cast<BuildInner*>(Allocate(alloc, sizeof(BuildInner)));
  node->base.leaf = false;
  node->child[0] = node->child[1] = nullptr;
  return node;
}

void SetNodeChildrenCallback(void* node_ptr, void** children, unsigned int child_count, void*) {
  auto* node = static_cast<BuildInner*>(node_ptr);
  for (unsigned i = 0; i < child_count; ++i) node->child[i] = static_cast<BuildNode*>(children[i]);
}

void SetNodeBoundsCallback(void* node_ptr, const RTCBounds** bounds, unsigned int child_count, void*) {
  auto* node = static_cast<BuildInner*>(node_ptr);
  for (unsigned i = 0; i < child_count; ++i) {
    node->lo[i][0] = bounds[i]->lower_x, node->lo[i][1] = bounds[i]->lower_y,
    node->lo[i][2] = bounds[i]->lower_z;
    node->hi[i][0] = bounds[i]->upper_x, node->hi[i][1] = bounds[i]->upper_y,
    node->hi[i][2] = bounds[i]->upper_z;
  }
}

void* CreateLeafCallback(RTCThreadLocalAllocator alloc, const RTCBuildPrimitive* prims, std::size_t count,
                         void* user) {
  const std::uint32_t anchor = static_cast<const BuildContext*>(user)->count;
  const std::size_t bytes = sizeof(BuildLeaf) + (count > 0 ? count - 1 : 0) * sizeof(std::uint32_t);
  auto* leaf = static_cast<BuildLeaf*>(Allocate(alloc, bytes));
  leaf->base.leaf = true;
  leaf->count = std::uint32_t(count);
  for (int k = 0; k < 3; ++k)
    leaf->lo[k] = +std::numeric_limits<float>::max(), leaf->hi[k] = -std::numeric_limits<float>::max();
  std::size_t kept = 0;
  for (std::size_t i = 0; i < count; ++i) {
    if (prims[i].primID >= anchor) continue;  // the anchor is no triangle: left out
    leaf->prims[kept++] = prims[i].primID;
    const float lo[3] = {prims[i].lower_x, prims[i].lower_y, prims[i].lower_z};
    const float hi[3] = {prims[i].upper_x, prims[i].upper_y, prims[i].upper_z};
    for (int k = 0; k < 3; ++k)
      leaf->lo[k] = std::min(leaf->lo[k], lo[k]), leaf->hi[k] = std::max(leaf->hi[k], hi[k]);
  }
  // Two fragments of one split triangle can end in the same leaf: one reference suffices.
  std::sort(leaf->prims, leaf->prims + kept);
  leaf->count = std::uint32_t(std::unique(leaf->prims, leaf->prims + kept) - leaf->prims);
  return leaf;
}

void SetSlotEmpty(BvhNode& node, int slot) {
  const Bounds3 empty;
  float* lo = slot == 0 ? node.lo0 : node.lo1;
  float* hi = slot == 0 ? node.hi0 : node.hi1;
  std::copy(empty.lo, empty.lo + 3, lo);
  std::copy(empty.hi, empty.hi + 3, hi);
  node.child[slot] = kInvalidIndex;
  node.count[slot] = 0;
}

void SetSlotBox(BvhNode& node, int slot, const float lo[3], const float hi[3]) {
  std::copy(lo, lo + 3, slot == 0 ? node.lo0 : node.lo1);
  std::copy(hi, hi + 3, slot == 0 ? node.hi0 : node.hi1);
}

bool IsEmptyLeaf(const BuildNode* n) { return n->leaf && reinterpret_cast<const BuildLeaf*>(n)->count == 0; }

// A node one of whose children is a leaf left empty (it held only the anchor) is replaced by
// its other child.
const BuildNode* SkipEmpty(const BuildNode* n) {
  while (!n->leaf) {
    const auto* inner = reinterpret_cast<const BuildInner*>(n);
    if (IsEmptyLeaf(inner->child[0]))
      n = inner->child[1];
    else if (IsEmptyLeaf(inner->child[1]))
      n = inner->child[0];
    else
      break;
  }
  return n;
}

// Flattens the build tree depth-first (left child first, so a node's left subtree follows it).
// With `refit` (a build whose anchor ended below the root), the boxes Embree gave the anchor's
// ancestors include it: slot boxes are then recomputed from the leaves up.
void Flatten(const BuildNode* root, GeometryChunk& chunk, bool refit) {
  root = SkipEmpty(root);
  struct Item {
    const BuildNode* node;
    std::uint32_t parent;
    int slot;
  };
  std::vector<Item> stack;
  auto emit_leaf = [&](const BuildLeaf* leaf, BvhNode& parent, int slot) {
    parent.child[slot] = std::uint32_t(chunk.refs.size());
    parent.count[slot] = leaf->count;
    chunk.refs.insert(chunk.refs.end(), leaf->prims, leaf->prims + leaf->count);
  };
  chunk.nodes.emplace_back();
  if (root->leaf) {
    const auto* leaf = reinterpret_cast<const BuildLeaf*>(root);
    SetSlotBox(chunk.nodes[0], 0, leaf->lo, leaf->hi);
    emit_leaf(leaf, chunk.nodes[0], 0);
    SetSlotEmpty(chunk.nodes[0], 1);
    return;
  }
  stack.push_back({root, kInvalidIndex, 0});
  while (!stack.empty()) {
    const Item item = stack.back();
    stack.pop_back();
    const auto* inner = reinterpret_cast<const BuildInner*>(item.node);
    std::uint32_t index = 0;
    if (item.parent != kInvalidIndex) {
      index = std::uint32_t(chunk.nodes.size());
      chunk.nodes.emplace_back();
      chunk.nodes[item.parent].child[item.slot] = index;
      chunk.nodes[item.parent].count[item.slot] = 0;
    }
    const BuildNode* child[2] = {SkipEmpty(inner->child[0]), SkipEmpty(inner->child[1])};
    for (int s = 0; s < 2; ++s) {
      const auto* leaf = reinterpret_cast<const BuildLeaf*>(child[s]);
      if (refit && child[s]->leaf)
        SetSlotBox(chunk.nodes[index], s, leaf->lo, leaf->hi);
      else
        SetSlotBox(chunk.nodes[index], s, inner->lo[s], inner->hi[s]);
    }
    // Leaves are emitted now; inner children are pushed right first so left pops first.
    for (int s = 0; s < 2; ++s)
      if (child[s]->leaf) emit_leaf(reinterpret_cast<const BuildLeaf*>(child[s]), chunk.nodes[index], s);
    for (int s = 1; s >= 0; --s)
      if (!child[s]->leaf) stack.push_back({child[s], index, s});
  }
  if (!refit) return;
  // Children follow their parents: one backward pass refits every inner slot.
  for (std::size_t i = chunk.nodes.size(); i-- > 0;) {
    BvhNode& node = chunk.nodes[i];
    for (int s = 0; s < 2; ++s) {
      if (node.count[s] > 0 || node.child[s] == kInvalidIndex) continue;
      const BvhNode& c = chunk.nodes[node.child[s]];
      float lo[3], hi[3];
      for (int k = 0; k < 3; ++k) {
        lo[k] = std::min(c.lo0[k], c.lo1[k]);  // an empty slot's box is inverted: min/max skip it
        hi[k] = std::max(c.hi0[k], c.hi1[k]);
      }
      SetSlotBox(node, s, lo, hi);
    }
  }
}

// Reorders chunk.triangles to the order in which refs first name them.
void ReorderTriangles(std::span<const Triangle> input, GeometryChunk& chunk) {
  std::vector<std::uint32_t> new_index(input.size(), kInvalidIndex);
  chunk.triangles.clear();
  chunk.triangles.reserve(input.size());
  for (std::uint32_t& ref : chunk.refs) {
    if (new_index[ref] == kInvalidIndex) {
      new_index[ref] = std::uint32_t(chunk.triangles.size());
      chunk.triangles.push_back(input[ref]);
    }
    ref = new_index[ref];
  }
  // Embree references every primitive; a triangle it dropped would be a bug in this file.
  OOC_CHECK(chunk.triangles.size() == input.size());
}

class BvhHandle {
 public:
  explicit BvhHandle(RTCDevice device) : bvh_(rtcNewBVH(device)) {}
  ~BvhHandle() {
    if (bvh_) rtcReleaseBVH(bvh_);
  }
  BvhHandle(const BvhHandle&) = delete;
  BvhHandle& operator=(const BvhHandle&) = delete;
  RTCBVH get() const { return bvh_; }

 private:
  RTCBVH bvh_;
};

[[noreturn]] void ThrowBuildFailure(RTCDevice device, std::size_t count) {
  const RTCError code = rtcGetDeviceError(device);
  const std::string text = "CONSTRUCTSBVH: Embree rtcBuildBVH failed on a chunk of " + std::to_string(count) +
                           " triangles (error code " + std::to_string(int(code)) + ")";
  if (code == RTC_ERROR_OUT_OF_MEMORY) ThrowResourceLimit(text + ": out of memory (lower --chunk-triangles)");
  ThrowBadInput(text);
}

double HalfArea(const Bounds3& b) {
  if (b.empty()) return 0.0;
  const double dx = double(b.hi[0]) - b.lo[0], dy = double(b.hi[1]) - b.lo[1], dz = double(b.hi[2]) - b.lo[2];
  return dx * dy + dy * dz + dz * dx;
}

// One rtcBuildBVH over prims[0, n) (n = the triangles, plus the anchor at prims[n] when
// `anchored`); the rest of `prims` is the room for spatial-split references.
const BuildNode* Build(RTCDevice device, RTCBVH bvh, std::span<const Triangle> triangles,
                       std::vector<RTCBuildPrimitive>& prims, bool anchored) {
  BuildContext ctx{triangles.data(), std::uint32_t(triangles.size())};
  RTCBuildArguments args = rtcDefaultBuildArguments();
  args.byteSize = sizeof(args);
  args.buildQuality = RTC_BUILD_QUALITY_HIGH;
  args.buildFlags = RTC_BUILD_FLAG_NONE;
  args.maxBranchingFactor = 2;    // the format's BvhNode is binary
  args.maxDepth = kSbvhMaxDepth;  // also with the anchor: its level is not always the one dropped
  args.sahBlockSize = 1;
  args.minLeafSize = 1;
  args.maxLeafSize = kSbvhMaxLeafSize;
  args.traversalCost = 1.0f;
  args.intersectionCost = 1.0f;
  args.bvh = bvh;
  args.primitives = prims.data();
  args.primitiveCount = triangles.size() + (anchored ? 1 : 0);
  args.primitiveArrayCapacity = prims.size();
  args.createNode = CreateNodeCallback;
  args.setNodeChildren = SetNodeChildrenCallback;
  args.setNodeBounds = SetNodeBoundsCallback;
  args.createLeaf = CreateLeafCallback;
  args.splitPrimitive = SplitPrimitiveCallback;
  args.buildProgress = nullptr;
  args.userPtr = &ctx;
  const auto* root = static_cast<const BuildNode*>(rtcBuildBVH(&args));
  if (!root) ThrowBuildFailure(device, triangles.size());
  return root;
}

// The chunk's tree of an anchored build: the root's child that is not the anchor's leaf, or
// null where the anchor is not alone in a child of the root.
const BuildNode* DropAnchor(const BuildNode* root) {
  if (root->leaf) return nullptr;
  const auto* inner = reinterpret_cast<const BuildInner*>(root);
  for (int s = 0; s < 2; ++s)
    if (IsEmptyLeaf(inner->child[s])) return inner->child[1 - s];  // CreateLeaf left the anchor out
  return nullptr;
}

// The split of the triangle `v` between the planes x[A] = lo and = hi by the plane x[A] = pos
// (lo <= pos <= hi), in one pass over its vertices and edges: the bounds of the left piece
// (lo..pos) and the right one (pos..hi), from the vertices in each slab and the edges'
// crossings of the three planes. A side's flag is false where its piece is empty. The axis is
// a template argument so that the other two coordinates are straight-line code (the splitter
// runs ~80 times per triangle in a build: docs/bench-prep.md).
template <int A>
void SplitSlab(const float* const (&v)[3], double lo, double pos, double hi, bool& l, double llo[3],
               double lhi[3], bool& r, double rlo[3], double rhi[3]) {
  constexpr int B = (A + 1) % 3, C = (A + 2) % 3;
  constexpr double kInf = std::numeric_limits<double>::infinity();
  for (int k = 0; k < 3; ++k) llo[k] = rlo[k] = kInf, lhi[k] = rhi[k] = -kInf;
  l = r = false;
  auto extend = [](double* blo, double* bhi, double x, double y, double z) {
    blo[A] = std::min(blo[A], x), bhi[A] = std::max(bhi[A], x);
    blo[B] = std::min(blo[B], y), bhi[B] = std::max(bhi[B], y);
    blo[C] = std::min(blo[C], z), bhi[C] = std::max(bhi[C], z);
  };
  const double d[3] = {v[0][A], v[1][A], v[2][A]};
  for (int i = 0; i < 3; ++i) {
    const double ad = d[i];
    if (lo <= ad && ad <= pos) extend(llo, lhi, ad, v[i][B], v[i][C]), l = true;
    if (pos <= ad && ad <= hi) extend(rlo, rhi, ad, v[i][B], v[i][C]), r = true;
  }
  // A plane crosses an edge only strictly inside the edge's extent on A: the lo and hi planes
  // only where the box cuts the triangle there (not on a reference's first split).
  const double tmin = std::min({d[0], d[1], d[2]}), tmax = std::max({d[0], d[1], d[2]});
  const bool cut_lo = tmin < lo, cut_hi = hi < tmax;
  for (int i = 0; i < 3; ++i) {
    const int j = i == 2 ? 0 : i + 1;
    const double ad = d[i], bd = d[j];
    const double emin = std::min(ad, bd), emax = std::max(ad, bd);
    const double ay = v[i][B], az = v[i][C], by = v[j][B], bz = v[j][C];
    auto crossing = [&](double value, double& y, double& z) {
      const double t = (value - ad) / (bd - ad);
      y = ay + t * (by - ay);
      z = az + t * (bz - az);
    };
    double y, z;
    if (cut_lo && emin < lo && lo < emax) crossing(lo, y, z), extend(llo, lhi, lo, y, z), l = true;
    if (emin < pos && pos < emax) {
      crossing(pos, y, z);
      extend(llo, lhi, pos, y, z), l = true;
      extend(rlo, rhi, pos, y, z), r = true;
    }
    if (cut_hi && emin < hi && hi < emax) crossing(hi, y, z), extend(rlo, rhi, hi, y, z), r = true;
  }
}

}  // namespace

void SplitTriangleBox(const Triangle& triangle, const Bounds3& box, int axis, float position, Bounds3& left,
                      Bounds3& right) {
  {
    // The common case: the box cuts the triangle along `axis` only (a reference's box is its
    // triangle's bounds, or a piece of it split along this axis before). The pieces are then
    // the triangle between box.lo[axis] and `position`, and between `position` and
    // box.hi[axis]: bounded from the three vertices and edges, no polygon clipping. Where a
    // piece reaches outside the box on another axis, the box does cut there: the general
    // clipping below.
    const float* const v[3] = {triangle.v0, triangle.v1, triangle.v2};
    double llo[3], lhi[3], rlo[3], rhi[3];
    bool l = false, r = false;
    const bool within = box.lo[axis] <= position && position <= box.hi[axis];
    if (within) {
      const double lo = box.lo[axis], pos = position, hi = box.hi[axis];
      if (axis == 0)
        SplitSlab<0>(v, lo, pos, hi, l, llo, lhi, r, rlo, rhi);
      else if (axis == 1)
        SplitSlab<1>(v, lo, pos, hi, l, llo, lhi, r, rlo, rhi);
      else
        SplitSlab<2>(v, lo, pos, hi, l, llo, lhi, r, rlo, rhi);
    }
    bool inside = l || r;
    for (int k = 0; k < 3 && inside; ++k) {
      if (k == axis) continue;
      if (l) inside = inside && llo[k] >= box.lo[k] && lhi[k] <= box.hi[k];
      if (r) inside = inside && rlo[k] >= box.lo[k] && rhi[k] <= box.hi[k];
    }
    if (inside) {
      Bounds3 left_box = box, right_box = box;
      left_box.hi[axis] = std::min(box.hi[axis], position);
      right_box.lo[axis] = std::max(box.lo[axis], position);
      if (l)
        StoreBounds(llo, lhi, left_box, left);
      else
        SetEmpty(left);
      if (r)
        StoreBounds(rlo, rhi, right_box, right);
      else
        SetEmpty(right);
      return;
    }
  }
  Polygon a, b;
  a.n = 3;
  const float* v[3] = {triangle.v0, triangle.v1, triangle.v2};
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 3; ++k) a.v[i].x[k] = v[i][k];
  // The part of the triangle inside the box. Only planes that cut the polygon clip it (none
  // on a reference's first split, when the box is the triangle's own bounds), the one that
  // cuts away most first: after it the others rarely cut anything.
  double tlo[3], thi[3];
  for (int k = 0; k < 3; ++k) {
    tlo[k] = std::min({a.v[0].x[k], a.v[1].x[k], a.v[2].x[k]});
    thi[k] = std::max({a.v[0].x[k], a.v[1].x[k], a.v[2].x[k]});
  }
  struct Plane {
    double cut;  // fraction of the triangle's extent outside the plane
    int axis;
    bool keep_above;
  };
  Plane planes[6];
  int n_planes = 0;
  for (int k = 0; k < 3; ++k) {
    const double extent = thi[k] - tlo[k];
    if (tlo[k] < box.lo[k]) planes[n_planes++] = {(box.lo[k] - tlo[k]) / extent, k, true};
    if (thi[k] > box.hi[k]) planes[n_planes++] = {(thi[k] - box.hi[k]) / extent, k, false};
  }
  for (int i = 1; i < n_planes; ++i)  // insertion sort, most cut first
    for (int j = i; j > 0 && planes[j].cut > planes[j - 1].cut; --j) std::swap(planes[j], planes[j - 1]);
  Polygon* cur = &a;
  Polygon* tmp = &b;
  for (int p = 0; p < n_planes && cur->n > 0; ++p) {
    const int k = planes[p].axis;
    const double value = planes[p].keep_above ? box.lo[k] : box.hi[k];
    bool cuts = false;
    for (int i = 0; i < cur->n && !cuts; ++i)
      cuts = planes[p].keep_above ? cur->v[i].x[k] < value : cur->v[i].x[k] > value;
    if (!cuts) continue;
    ClipPolygon(*cur, k, value, planes[p].keep_above, *tmp);
    std::swap(cur, tmp);
  }
  if (cur->n == 0) {
    // Rounding lost the piece (the box is a sliver around it): split the box itself, which
    // stays conservative.
    left = right = box;
    left.hi[axis] = std::min(left.hi[axis], position);
    right.lo[axis] = std::max(right.lo[axis], position);
    if (left.empty()) SetEmpty(left);
    if (right.empty()) SetEmpty(right);
    return;
  }
  // One pass over the polygon's edges: vertices go to their side, edge crossings to both.
  constexpr double kInf = std::numeric_limits<double>::infinity();
  double llo[3] = {kInf, kInf, kInf}, lhi[3] = {-kInf, -kInf, -kInf};
  double rlo[3] = {kInf, kInf, kInf}, rhi[3] = {-kInf, -kInf, -kInf};
  auto extend = [](double* lo, double* hi, const double* p) {
    for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], p[k]), hi[k] = std::max(hi[k], p[k]);
  };
  const double pos = position;
  for (int i = 0; i < cur->n; ++i) {
    const Point& p = cur->v[i];
    const Point& q = cur->v[i + 1 == cur->n ? 0 : i + 1];
    const double pd = p.x[axis], qd = q.x[axis];
    if (pd <= pos) extend(llo, lhi, p.x);
    if (pd >= pos) extend(rlo, rhi, p.x);
    if ((pd < pos && pos < qd) || (qd < pos && pos < pd)) {
      const double t = (pos - pd) / (qd - pd);
      Point c;
      for (int k = 0; k < 3; ++k) c.x[k] = p.x[k] + t * (q.x[k] - p.x[k]);
      c.x[axis] = pos;
      extend(llo, lhi, c.x);
      extend(rlo, rhi, c.x);
    }
  }
  Bounds3 left_box = box, right_box = box;
  left_box.hi[axis] = std::min(box.hi[axis], position);
  right_box.lo[axis] = std::max(box.lo[axis], position);
  if (llo[0] <= lhi[0])
    StoreBounds(llo, lhi, left_box, left);
  else
    SetEmpty(left);
  if (rlo[0] <= rhi[0])
    StoreBounds(rlo, rhi, right_box, right);
  else
    SetEmpty(right);
}

GeometryChunk ConstructSbvh(RTCDevice device, std::span<const Triangle> triangles,
                            const Bounds3& split_reference) {
  GeometryChunk chunk;
  if (triangles.size() > (std::size_t(1) << 31))
    ThrowResourceLimit("CONSTRUCTSBVH: a chunk of " + std::to_string(triangles.size()) +
                       " triangles exceeds 2^31 (lower --chunk-triangles)");
  if (triangles.empty()) {
    chunk.nodes.emplace_back();
    SetSlotEmpty(chunk.nodes[0], 0);
    SetSlotEmpty(chunk.nodes[0], 1);
    return chunk;
  }

  std::vector<RTCBuildPrimitive> prims(triangles.size() * kSbvhSplitFactor + 1);  // + the anchor
  for (std::size_t i = 0; i < triangles.size(); ++i) {
    const Triangle& t = triangles[i];
    Bounds3 b;
    for (const float* p : {t.v0, t.v1, t.v2}) {
      if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2]))
        ThrowBadInput("CONSTRUCTSBVH: triangle " + std::to_string(t.prim_id) + " has a non-finite vertex");
      b.Extend(p);
    }
    chunk.bounds.Extend(b);
    RTCBuildPrimitive& prim = prims[i];
    prim.lower_x = b.lo[0], prim.lower_y = b.lo[1], prim.lower_z = b.lo[2];
    prim.upper_x = b.hi[0], prim.upper_y = b.hi[1], prim.upper_z = b.hi[2];
    prim.geomID = 0;
    prim.primID = std::uint32_t(i);
  }

  // The anchor (see the top of this file): a point at chunk.lo + L on every axis, with L such
  // that the root box [chunk.lo, chunk.lo + L] has at least the reference's surface area.
  // Only where the reference is clearly larger than the chunk and the chunk cannot be one leaf.
  const std::uint32_t n = std::uint32_t(triangles.size());
  const double chunk_area = HalfArea(chunk.bounds);
  double reference_area = split_reference.empty() ? 0.0 : HalfArea(split_reference);
  // Small inputs (sbvh.h): no spatial-split search in nodes of fewer than
  // kSbvhSpatialSplitMinNodeTriangles triangles' share of the chunk's area.
  if (n >= kSbvhSmallInputMinTriangles)
    reference_area = std::max(reference_area, chunk_area * kSbvhSpatialSplitMinNodeTriangles /
                                                  (kEmbreeSpatialSplitAreaThreshold * double(n)));
  const bool anchored = n > kSbvhMaxLeafSize && reference_area > kSbvhAnchorMinAreaRatio * chunk_area;
  if (anchored) {
    float extent = 0.0f;
    for (int k = 0; k < 3; ++k) extent = std::max(extent, chunk.bounds.hi[k] - chunk.bounds.lo[k]);
    const float side = std::max(float(std::sqrt(reference_area / 3.0)), 2.0f * extent);
    RTCBuildPrimitive& anchor = prims[n];
    anchor.lower_x = anchor.upper_x = chunk.bounds.lo[0] + side;
    anchor.lower_y = anchor.upper_y = chunk.bounds.lo[1] + side;
    anchor.lower_z = anchor.upper_z = chunk.bounds.lo[2] + side;
    anchor.geomID = 0;
    anchor.primID = n;
  }

  BvhHandle bvh(device);
  if (!bvh.get()) ThrowBuildFailure(device, triangles.size());
  const BuildNode* root = Build(device, bvh.get(), triangles, prims, anchored);
  std::vector<RTCBuildPrimitive>().swap(prims);
  // The anchor alone in a child of the root (as far as seen, unless the reference is less than
  // ~10x the chunk): the tree is the other child. Else it is left out of its leaf and the boxes
  // are refitted.
  const BuildNode* tree = anchored ? DropAnchor(root) : root;
  Flatten(tree ? tree : root, chunk, tree == nullptr);
  ReorderTriangles(triangles, chunk);
  return chunk;  // the build tree goes with `bvh`
}

}  // namespace ooc::prep
