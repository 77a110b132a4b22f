// CONSTRUCTSBVH (seed Algorithm 1, line 4; seed §1.2: the SBVH of [Stich et al. 2009]).
//
// Embree's rtcBuildBVH does the SAH search with spatial splits; this file supplies the
// callbacks: build nodes in Embree's thread-local allocator, an exact triangle splitter, and
// a final pass that flattens the build tree into layout::BvhNode (node 0 = root).
#include "ooc/prep/sbvh.h"

#include <algorithm>
#include <cmath>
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
};

// ---- exact clipping ------------------------------------------------------------------------

constexpr int kMaxPolygon = 16;  // a triangle clipped by 7 planes has at most 10 vertices

struct Polygon {
  double v[kMaxPolygon][3];
  int n = 0;
};

// Sutherland–Hodgman against one axis-aligned half-space: keeps x[axis] <= value (below) or
// x[axis] >= value (!below). Intersection points get exactly `value` on the axis.
void ClipPolygon(const Polygon& in, int axis, double value, bool below, Polygon& out) {
  out.n = 0;
  if (in.n == 0) return;
  auto inside = [&](const double* p) { return below ? p[axis] <= value : p[axis] >= value; };
  for (int i = 0; i < in.n; ++i) {
    const double* a = in.v[i];
    const double* b = in.v[(i + 1) % in.n];
    const bool ia = inside(a), ib = inside(b);
    if (ia) {
      std::copy(a, a + 3, out.v[out.n++]);
    }
    if (ia != ib) {
      const double t = (value - a[axis]) / (b[axis] - a[axis]);
      double* c = out.v[out.n++];
      for (int k = 0; k < 3; ++k) c[k] = a[k] + t * (b[k] - a[k]);
      c[axis] = value;
    }
  }
}

float RoundDown(double d) {
  float f = static_cast<float>(d);
  if (double(f) > d) f = std::nextafter(f, -std::numeric_limits<float>::infinity());
  return f;
}
float RoundUp(double d) {
  float f = static_cast<float>(d);
  if (double(f) < d) f = std::nextafter(f, std::numeric_limits<float>::infinity());
  return f;
}

void SetEmpty(Bounds3& b) { b = Bounds3{}; }

// Bounds of the polygon, rounded outward, intersected with `box`.
void PolygonBounds(const Polygon& p, const Bounds3& box, Bounds3& out) {
  if (p.n == 0) return SetEmpty(out);
  double lo[3], hi[3];
  for (int k = 0; k < 3; ++k) lo[k] = hi[k] = p.v[0][k];
  for (int i = 1; i < p.n; ++i)
    for (int k = 0; k < 3; ++k) {
      lo[k] = std::min(lo[k], p.v[i][k]);
      hi[k] = std::max(hi[k], p.v[i][k]);
    }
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
  SplitTriangleBox(ctx->triangles[prim->primID], box, int(dim), pos, left, right);
  *left_o = RTCBounds{left.lo[0], left.lo[1], left.lo[2], 0.0f, left.hi[0], left.hi[1], left.hi[2], 0.0f};
  *right_o = RTCBounds{right.lo[0], right.lo[1], right.lo[2], 0.0f, right.hi[0], right.hi[1], right.hi[2], 0.0f};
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
    node->lo[i][0] = bounds[i]->lower_x, node->lo[i][1] = bounds[i]->lower_y, node->lo[i][2] = bounds[i]->lower_z;
    node->hi[i][0] = bounds[i]->upper_x, node->hi[i][1] = bounds[i]->upper_y, node->hi[i][2] = bounds[i]->upper_z;
  }
}

void* CreateLeafCallback(RTCThreadLocalAllocator alloc, const RTCBuildPrimitive* prims, std::size_t count, void*) {
  const std::size_t bytes = sizeof(BuildLeaf) + (count > 0 ? count - 1 : 0) * sizeof(std::uint32_t);
  auto* leaf = static_cast<BuildLeaf*>(Allocate(alloc, bytes));
  leaf->base.leaf = true;
  leaf->count = std::uint32_t(count);
  for (int k = 0; k < 3; ++k) leaf->lo[k] = +std::numeric_limits<float>::max(), leaf->hi[k] = -std::numeric_limits<float>::max();
  for (std::size_t i = 0; i < count; ++i) {
    leaf->prims[i] = prims[i].primID;
    const float lo[3] = {prims[i].lower_x, prims[i].lower_y, prims[i].lower_z};
    const float hi[3] = {prims[i].upper_x, prims[i].upper_y, prims[i].upper_z};
    for (int k = 0; k < 3; ++k) leaf->lo[k] = std::min(leaf->lo[k], lo[k]), leaf->hi[k] = std::max(leaf->hi[k], hi[k]);
  }
  // Two fragments of one split triangle can end in the same leaf: one reference suffices.
  std::sort(leaf->prims, leaf->prims + count);
  leaf->count = std::uint32_t(std::unique(leaf->prims, leaf->prims + count) - leaf->prims);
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

// Flattens the build tree depth-first (left child first, so a node's left subtree follows it).
void Flatten(const BuildNode* root, GeometryChunk& chunk) {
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
    for (int s = 0; s < 2; ++s) SetSlotBox(chunk.nodes[index], s, inner->lo[s], inner->hi[s]);
    // Leaves are emitted now; inner children are pushed right first so left pops first.
    for (int s = 0; s < 2; ++s)
      if (inner->child[s]->leaf) emit_leaf(reinterpret_cast<const BuildLeaf*>(inner->child[s]), chunk.nodes[index], s);
    for (int s = 1; s >= 0; --s)
      if (!inner->child[s]->leaf) stack.push_back({inner->child[s], index, s});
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

}  // namespace

void SplitTriangleBox(const Triangle& triangle, const Bounds3& box, int axis, float position, Bounds3& left,
                      Bounds3& right) {
  Polygon a, b;
  a.n = 3;
  const float* v[3] = {triangle.v0, triangle.v1, triangle.v2};
  bool inside_box = true;
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 3; ++k) {
      a.v[i][k] = v[i][k];
      inside_box = inside_box && v[i][k] >= box.lo[k] && v[i][k] <= box.hi[k];
    }
  // The part of the triangle inside the box (the whole triangle on its first split).
  if (!inside_box) {
    for (int k = 0; k < 3; ++k) {
      ClipPolygon(a, k, box.lo[k], false, b);
      ClipPolygon(b, k, box.hi[k], true, a);
    }
  }
  if (a.n == 0) {
    // Rounding lost the piece (the box is a sliver around it): split the box itself, which
    // stays conservative.
    left = right = box;
    left.hi[axis] = std::min(left.hi[axis], position);
    right.lo[axis] = std::max(right.lo[axis], position);
    if (left.empty()) SetEmpty(left);
    if (right.empty()) SetEmpty(right);
    return;
  }
  Bounds3 left_box = box, right_box = box;
  left_box.hi[axis] = std::min(box.hi[axis], position);
  right_box.lo[axis] = std::max(box.lo[axis], position);
  ClipPolygon(a, axis, position, true, b);
  PolygonBounds(b, left_box, left);
  ClipPolygon(a, axis, position, false, b);
  PolygonBounds(b, right_box, right);
}

GeometryChunk ConstructSbvh(RTCDevice device, std::span<const Triangle> triangles) {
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

  std::vector<RTCBuildPrimitive> prims(triangles.size() * kSbvhSplitFactor);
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

  BvhHandle bvh(device);
  if (!bvh.get()) ThrowBuildFailure(device, triangles.size());
  BuildContext ctx{triangles.data()};
  RTCBuildArguments args = rtcDefaultBuildArguments();
  args.byteSize = sizeof(args);
  args.buildQuality = RTC_BUILD_QUALITY_HIGH;
  args.buildFlags = RTC_BUILD_FLAG_NONE;
  args.maxBranchingFactor = 2;  // the format's BvhNode is binary
  args.maxDepth = kSbvhMaxDepth;
  args.sahBlockSize = 1;
  args.minLeafSize = 1;
  args.maxLeafSize = kSbvhMaxLeafSize;
  args.traversalCost = 1.0f;
  args.intersectionCost = 1.0f;
  args.bvh = bvh.get();
  args.primitives = prims.data();
  args.primitiveCount = triangles.size();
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
  std::vector<RTCBuildPrimitive>().swap(prims);

  Flatten(root, chunk);
  ReorderTriangles(triangles, chunk);
  return chunk;  // the build tree goes with `bvh`
}

}  // namespace ooc::prep
