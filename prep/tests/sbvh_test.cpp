// Tests of CONSTRUCTSBVH (sbvh.h): the triangle splitter, the tree's validity and ray casts
// against brute force.
#include "ooc/prep/geometry/sbvh.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "ooc/format/error.h"
#include "ooc/prep/geometry/embree_device.h"

namespace ooc::prep {
namespace {

using layout::BvhNode;
using layout::kInvalidIndex;
using layout::Triangle;

struct V3 {
  double x, y, z;
};
V3 Sub(V3 a, V3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
V3 Cross(V3 a, V3 b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
double Dot(V3 a, V3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
V3 Vertex(const Triangle& t, int i) {
  const float* v = i == 0 ? t.v0 : i == 1 ? t.v1 : t.v2;
  return {v[0], v[1], v[2]};
}
double Get(V3 v, int k) { return k == 0 ? v.x : k == 1 ? v.y : v.z; }

Triangle MakeTriangle(V3 a, V3 b, V3 c, std::uint32_t id) {
  Triangle t{};
  const V3 v[3] = {a, b, c};
  float* out[3] = {t.v0, t.v1, t.v2};
  for (int i = 0; i < 3; ++i) out[i][0] = float(v[i].x), out[i][1] = float(v[i].y), out[i][2] = float(v[i].z);
  t.prim_id = id;
  t.material = id % 7;
  return t;
}

std::vector<Triangle> RandomSoup(std::size_t n, std::uint32_t seed, double size) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0), d(-size, size);
  std::vector<Triangle> tris;
  for (std::size_t i = 0; i < n; ++i) {
    const V3 c{u(rng), u(rng), u(rng)};
    tris.push_back(MakeTriangle({c.x + d(rng), c.y + d(rng), c.z + d(rng)},
                                {c.x + d(rng), c.y + d(rng), c.z + d(rng)},
                                {c.x + d(rng), c.y + d(rng), c.z + d(rng)}, std::uint32_t(i)));
  }
  return tris;
}

// Long thin triangles along two diagonals of the unit cube, crossing each other (an X): their
// boxes are nearly the whole cube, so only spatial splits give tight boxes.
std::vector<Triangle> DiagonalSlivers(std::size_t n, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0), w(-0.01, 0.01);
  std::vector<Triangle> tris;
  for (std::size_t i = 0; i < n; ++i) {
    V3 a{u(rng) * 0.1, u(rng) * 0.1, u(rng) * 0.1};
    V3 b{1 - u(rng) * 0.1, 1 - u(rng) * 0.1, 1 - u(rng) * 0.1};
    if (i % 2 == 1) std::swap(a.x, b.x);
    const V3 c{b.x + w(rng), b.y + w(rng), b.z + w(rng)};
    tris.push_back(MakeTriangle(a, b, c, std::uint32_t(i)));
  }
  return tris;
}

// ---- independent geometry for the checks ---------------------------------------------------

struct Box {
  double lo[3], hi[3];
};
Box SlotBox(const BvhNode& n, int s) {
  const float* lo = s == 0 ? n.lo0 : n.lo1;
  const float* hi = s == 0 ? n.hi0 : n.hi1;
  return {{lo[0], lo[1], lo[2]}, {hi[0], hi[1], hi[2]}};
}
bool Contains(const Box& outer, const Box& inner) {
  for (int k = 0; k < 3; ++k)
    if (inner.lo[k] < outer.lo[k] || inner.hi[k] > outer.hi[k]) return false;
  return true;
}
bool ContainsPoint(const Box& b, V3 p, double eps) {
  for (int k = 0; k < 3; ++k)
    if (Get(p, k) < b.lo[k] - eps || Get(p, k) > b.hi[k] + eps) return false;
  return true;
}

// Does the triangle meet the box (expanded by eps)? Clips the triangle polygon by the six
// planes; an independent re-implementation of what the builder does.
bool TriangleMeetsBox(const Triangle& t, const Box& b, double eps) {
  std::vector<V3> poly = {Vertex(t, 0), Vertex(t, 1), Vertex(t, 2)};
  for (int k = 0; k < 3; ++k)
    for (int side = 0; side < 2; ++side) {
      const double value = side == 0 ? b.lo[k] - eps : b.hi[k] + eps;
      auto inside = [&](V3 p) { return side == 0 ? Get(p, k) >= value : Get(p, k) <= value; };
      std::vector<V3> out;
      for (std::size_t i = 0; i < poly.size(); ++i) {
        const V3 p = poly[i], q = poly[(i + 1) % poly.size()];
        if (inside(p)) out.push_back(p);
        if (inside(p) != inside(q)) {
          const double s = (value - Get(p, k)) / (Get(q, k) - Get(p, k));
          out.push_back({p.x + s * (q.x - p.x), p.y + s * (q.y - p.y), p.z + s * (q.z - p.z)});
        }
      }
      poly.swap(out);
      if (poly.empty()) return false;
    }
  return true;
}

struct LeafRef {
  Box box;
  std::uint32_t first, count;
};

struct TreeFacts {
  std::vector<LeafRef> leaves;
  std::size_t internal_visits = 0;
  std::uint32_t max_depth = 0;
};

// Walks the tree from node 0, checking structure and that each internal slot's box contains
// the child node's two slot boxes. Fails the test on any violation.
TreeFacts CheckStructure(const GeometryChunk& chunk) {
  TreeFacts facts;
  std::vector<int> visits(chunk.nodes.size(), 0);
  struct Item {
    std::uint32_t node, depth;
  };
  std::vector<Item> stack{{0, 1}};
  EXPECT_FALSE(chunk.nodes.empty());
  while (!stack.empty()) {
    const Item it = stack.back();
    stack.pop_back();
    EXPECT_LT(it.node, chunk.nodes.size());
    if (it.node >= chunk.nodes.size()) continue;
    EXPECT_EQ(visits[it.node]++, 0) << "node " << it.node << " reached twice";
    ++facts.internal_visits;
    facts.max_depth = std::max(facts.max_depth, it.depth);
    const BvhNode& n = chunk.nodes[it.node];
    for (int s = 0; s < 2; ++s) {
      const Box box = SlotBox(n, s);
      if (n.count[s] > 0) {
        EXPECT_LE(std::uint64_t(n.child[s]) + n.count[s], chunk.refs.size());
        EXPECT_LE(n.count[s], kSbvhMaxLeafSize);
        facts.leaves.push_back({box, n.child[s], n.count[s]});
      } else if (n.child[s] != kInvalidIndex) {
        EXPECT_LT(n.child[s], chunk.nodes.size());
        if (n.child[s] >= chunk.nodes.size()) continue;
        const BvhNode& c = chunk.nodes[n.child[s]];
        EXPECT_TRUE(Contains(box, SlotBox(c, 0))) << "node " << it.node << " slot " << s;
        EXPECT_TRUE(Contains(box, SlotBox(c, 1)) || c.count[1] == 0) << "node " << it.node << " slot " << s;
        stack.push_back({n.child[s], it.depth + 1});
      } else {
        EXPECT_GT(box.lo[0], box.hi[0]) << "an empty slot must have an inverted box";
      }
    }
  }
  EXPECT_EQ(facts.internal_visits, chunk.nodes.size()) << "unreachable nodes";
  EXPECT_LE(facts.max_depth, kSbvhMaxDepth);
  return facts;
}

// The validity checks: every triangle reachable, refs in range, each leaf box meets
// each triangle it references, and the leaf boxes referencing a triangle cover it.
void CheckSbvh(const GeometryChunk& chunk, std::span<const Triangle> input, int samples_per_edge = 6) {
  ASSERT_EQ(chunk.triangles.size(), input.size());
  const TreeFacts facts = CheckStructure(chunk);
  // Same triangles (as a multiset of prim ids).
  std::vector<std::uint32_t> a, b;
  for (const Triangle& t : input) a.push_back(t.prim_id);
  for (const Triangle& t : chunk.triangles) b.push_back(t.prim_id);
  std::sort(a.begin(), a.end());
  std::sort(b.begin(), b.end());
  EXPECT_EQ(a, b);
  // Leaves cover refs exactly; every triangle referenced.
  std::vector<std::vector<std::size_t>> leaves_of(chunk.triangles.size());
  std::size_t refs_seen = 0;
  for (std::size_t l = 0; l < facts.leaves.size(); ++l) {
    const LeafRef& leaf = facts.leaves[l];
    for (std::uint32_t r = leaf.first; r < leaf.first + leaf.count && r < chunk.refs.size(); ++r) {
      ++refs_seen;
      const std::uint32_t t = chunk.refs[r];
      ASSERT_LT(t, chunk.triangles.size());
      leaves_of[t].push_back(l);
    }
  }
  EXPECT_EQ(refs_seen, chunk.refs.size()) << "refs not referenced by exactly one leaf";
  double extent = 0;
  for (int k = 0; k < 3; ++k) extent = std::max(extent, double(chunk.bounds.hi[k]) - chunk.bounds.lo[k]);
  const double eps = 1e-6 * extent;
  for (std::size_t t = 0; t < chunk.triangles.size(); ++t) {
    const Triangle& tri = chunk.triangles[t];
    ASSERT_FALSE(leaves_of[t].empty()) << "triangle " << tri.prim_id << " is unreachable";
    for (std::size_t l : leaves_of[t])
      EXPECT_TRUE(TriangleMeetsBox(tri, facts.leaves[l].box, eps))
          << "leaf box misses triangle " << tri.prim_id;
    const V3 p0 = Vertex(tri, 0), p1 = Vertex(tri, 1), p2 = Vertex(tri, 2);
    for (int i = 0; i <= samples_per_edge; ++i)
      for (int j = 0; i + j <= samples_per_edge; ++j) {
        const double u = double(i) / samples_per_edge, v = double(j) / samples_per_edge, w = 1 - u - v;
        const V3 p{w * p0.x + u * p1.x + v * p2.x, w * p0.y + u * p1.y + v * p2.y,
                   w * p0.z + u * p1.z + v * p2.z};
        bool covered = false;
        for (std::size_t l : leaves_of[t]) covered = covered || ContainsPoint(facts.leaves[l].box, p, eps);
        EXPECT_TRUE(covered) << "point (" << u << "," << v << ") of triangle " << tri.prim_id
                             << " outside its leaves";
        if (!covered) return;
      }
  }
  // The root's boxes lie in the chunk bounds and every vertex lies in the chunk bounds.
  const Box cb{{chunk.bounds.lo[0], chunk.bounds.lo[1], chunk.bounds.lo[2]},
               {chunk.bounds.hi[0], chunk.bounds.hi[1], chunk.bounds.hi[2]}};
  EXPECT_TRUE(Contains(cb, SlotBox(chunk.nodes[0], 0)));
  for (const Triangle& tri : chunk.triangles)
    for (int i = 0; i < 3; ++i) EXPECT_TRUE(ContainsPoint(cb, Vertex(tri, i), 0.0));
}

// ---- ray casting ---------------------------------------------------------------------------

struct Ray {
  V3 o, d;
};

// Möller–Trumbore in double; the same function for brute force and traversal.
bool IntersectTriangle(const Ray& r, const Triangle& t, double& t_hit) {
  const V3 p0 = Vertex(t, 0), e1 = Sub(Vertex(t, 1), p0), e2 = Sub(Vertex(t, 2), p0);
  const V3 pv = Cross(r.d, e2);
  const double det = Dot(e1, pv);
  if (std::abs(det) < 1e-300) return false;
  const double inv = 1.0 / det;
  const V3 tv = Sub(r.o, p0);
  const double u = Dot(tv, pv) * inv;
  if (u < 0 || u > 1) return false;
  const V3 qv = Cross(tv, e1);
  const double v = Dot(r.d, qv) * inv;
  if (v < 0 || u + v > 1) return false;
  const double tt = Dot(e2, qv) * inv;
  if (tt <= 0) return false;
  t_hit = tt;
  return true;
}

// Slab test with a relative slack: the box test must never reject a box that a triangle hit
// (computed by a different formula) inside it would need, e.g. for coplanar triangles.
bool HitsBox(const Ray& r, const Box& b, double t_max) {
  constexpr double kSlack = 1e-9;
  double t0 = 0, t1 = t_max * (1 + kSlack);
  for (int k = 0; k < 3; ++k) {
    const double o = Get(r.o, k), d = Get(r.d, k);
    if (d == 0) {
      if (o < b.lo[k] || o > b.hi[k]) return false;
      continue;
    }
    double a = (b.lo[k] - o) / d, c = (b.hi[k] - o) / d;
    if (a > c) std::swap(a, c);
    t0 = std::max(t0, a * (1 - kSlack) - kSlack);
    t1 = std::min(t1, c * (1 + kSlack) + kSlack);
    if (t0 > t1) return false;
  }
  return true;
}

struct Hit {
  double t = INFINITY;
  std::uint32_t prim = kInvalidIndex;
};

Hit BruteForce(const Ray& r, std::span<const Triangle> tris) {
  Hit h;
  for (const Triangle& t : tris) {
    double th;
    if (IntersectTriangle(r, t, th) && th < h.t) h = {th, t.prim_id};
  }
  return h;
}

Hit Traverse(const Ray& r, const GeometryChunk& c) {
  Hit h;
  std::vector<std::uint32_t> stack{0};
  while (!stack.empty()) {
    const BvhNode& n = c.nodes[stack.back()];
    stack.pop_back();
    for (int s = 0; s < 2; ++s) {
      if (n.count[s] == 0 && n.child[s] == kInvalidIndex) continue;
      if (!HitsBox(r, SlotBox(n, s), h.t)) continue;
      if (n.count[s] == 0) {
        stack.push_back(n.child[s]);
        continue;
      }
      for (std::uint32_t i = n.child[s]; i < n.child[s] + n.count[s]; ++i) {
        const Triangle& t = c.triangles[c.refs[i]];
        double th;
        if (IntersectTriangle(r, t, th) && th < h.t) h = {th, t.prim_id};
      }
    }
  }
  return h;
}

void CheckRays(const GeometryChunk& chunk, std::span<const Triangle> input, int rays, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-0.2, 1.2), d(-1, 1), u01(0, 1);
  int hits = 0, mismatches = 0;
  for (int i = 0; i < rays; ++i) {
    Ray r{{u(rng), u(rng), u(rng)}, {d(rng), d(rng), d(rng)}};
    if (i % 5 == 0) r.d = {0, 0, d(rng) > 0 ? 1.0 : -1.0};  // axis-parallel rays too
    if (i % 2 == 1) {  // aimed at a random point of a random triangle: most of these hit
      const Triangle& t = input[std::size_t(rng() % input.size())];
      double a = u01(rng), b = u01(rng);
      if (a + b > 1) a = 1 - a, b = 1 - b;
      const V3 p0 = Vertex(t, 0), e1 = Sub(Vertex(t, 1), p0), e2 = Sub(Vertex(t, 2), p0);
      r.d = Sub({p0.x + a * e1.x + b * e2.x, p0.y + a * e1.y + b * e2.y, p0.z + a * e1.z + b * e2.z}, r.o);
    }
    const Hit want = BruteForce(r, input), got = Traverse(r, chunk);
    if (want.prim != kInvalidIndex) ++hits;
    if (want.t != got.t) {
      ++mismatches;
      ADD_FAILURE() << "ray " << i << ": brute force t=" << want.t << " prim " << want.prim
                    << ", BVH t=" << got.t << " prim " << got.prim;
      if (mismatches > 5) return;
    }
  }
  EXPECT_GT(hits, rays / 3) << "too few rays hit: the comparison would be vacuous";
}

class Sbvh : public ::testing::Test {
 protected:
  EmbreeDevice device_{"threads=2"};
};

TEST(SbvhSplit, ClipsTheTrianglePolygonNotJustTheBox) {
  const Triangle t = MakeTriangle({0, 0, 0}, {2, 0, 0}, {0, 2, 0}, 0);
  Bounds3 box, left, right;
  for (int k = 0; k < 3; ++k) box.lo[k] = 0, box.hi[k] = k < 2 ? 2 : 0;
  SplitTriangleBox(t, box, 0, 1.0f, left, right);
  EXPECT_FLOAT_EQ(left.lo[0], 0);
  EXPECT_FLOAT_EQ(left.hi[0], 1);
  EXPECT_FLOAT_EQ(left.hi[1], 2);
  EXPECT_FLOAT_EQ(right.lo[0], 1);
  EXPECT_FLOAT_EQ(right.hi[0], 2);
  EXPECT_FLOAT_EQ(right.hi[1], 1);
  // The part above y = 1 is the corner (0,1)-(1,1)-(0,2); splitting it at x = 0.5 leaves a
  // right piece reaching x = 1 only (an edge-only splitter would answer x up to 2).
  box.lo[1] = 1;
  SplitTriangleBox(t, box, 0, 0.5f, left, right);
  EXPECT_FLOAT_EQ(left.lo[0], 0);
  EXPECT_FLOAT_EQ(left.hi[0], 0.5f);
  EXPECT_FLOAT_EQ(left.lo[1], 1);
  EXPECT_FLOAT_EQ(left.hi[1], 2);
  EXPECT_FLOAT_EQ(right.lo[0], 0.5f);
  EXPECT_FLOAT_EQ(right.hi[0], 1.0f);
  EXPECT_FLOAT_EQ(right.lo[1], 1);
  EXPECT_FLOAT_EQ(right.hi[1], 1.5f);
  // A plane beyond the piece inside the box: that side is empty.
  SplitTriangleBox(t, box, 0, 1.5f, left, right);
  EXPECT_TRUE(right.empty());
  EXPECT_FLOAT_EQ(left.hi[0], 1.0f);
}

// The splitter against an independent clipping of the triangle by the box and the half-space,
// on random triangles, boxes (the triangle's bounds, shrunk on random axes: the fast path for
// one axis, the polygon clipping for several) and planes: each side's box contains the exact
// piece (conservative) and lies within a few float steps of it (tight).
TEST(SbvhSplit, MatchesExactClippingOnRandomBoxes) {
  std::mt19937 rng(31);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  auto clip = [](std::vector<V3> poly, int k, double value, bool keep_above) {
    std::vector<V3> out;
    for (std::size_t i = 0; i < poly.size(); ++i) {
      const V3 p = poly[i], q = poly[(i + 1) % poly.size()];
      const bool ip = keep_above ? Get(p, k) >= value : Get(p, k) <= value;
      const bool iq = keep_above ? Get(q, k) >= value : Get(q, k) <= value;
      if (ip) out.push_back(p);
      if (ip != iq) {
        const double t = (value - Get(p, k)) / (Get(q, k) - Get(p, k));
        out.push_back({p.x + t * (q.x - p.x), p.y + t * (q.y - p.y), p.z + t * (q.z - p.z)});
      }
    }
    return out;
  };
  int checked = 0, multi_axis = 0;
  for (int iter = 0; iter < 4000; ++iter) {
    const Triangle t =
        MakeTriangle({u(rng), u(rng), u(rng)}, {u(rng), u(rng), u(rng)}, {u(rng), u(rng), u(rng)}, 0);
    Bounds3 box;
    for (const float* p : {t.v0, t.v1, t.v2}) box.Extend(p);
    const int axis = int(rng() % 3);
    int shrunk_other = 0;
    for (int k = 0; k < 3; ++k) {
      if (k != axis && rng() % 3 != 0) continue;  // the split axis often, the others sometimes
      const float e = box.hi[k] - box.lo[k];
      box.lo[k] += float(0.3 * u(rng)) * e;
      box.hi[k] -= float(0.3 * u(rng)) * e;
      shrunk_other += k != axis;
    }
    const float pos = box.lo[axis] + float(u(rng)) * (box.hi[axis] - box.lo[axis]);
    Bounds3 left, right;
    SplitTriangleBox(t, box, axis, pos, left, right);
    std::vector<V3> piece = {Vertex(t, 0), Vertex(t, 1), Vertex(t, 2)};
    for (int k = 0; k < 3; ++k) {
      piece = clip(piece, k, box.lo[k], true);
      piece = clip(piece, k, box.hi[k], false);
    }
    if (piece.empty()) continue;
    for (int side = 0; side < 2; ++side) {
      const std::vector<V3> part = clip(piece, axis, pos, side == 1);
      const Bounds3& got = side == 0 ? left : right;
      if (part.empty()) continue;
      Box exact{{1e300, 1e300, 1e300}, {-1e300, -1e300, -1e300}};
      for (const V3& p : part)
        for (int k = 0; k < 3; ++k)
          exact.lo[k] = std::min(exact.lo[k], Get(p, k)), exact.hi[k] = std::max(exact.hi[k], Get(p, k));
      for (int k = 0; k < 3; ++k) {
        const double slack = 1e-6;  // a few float steps at these magnitudes (~1)
        ASSERT_LE(got.lo[k], exact.lo[k] + 1e-12)
            << "iteration " << iter << " side " << side << " axis " << k;
        ASSERT_GE(got.hi[k], exact.hi[k] - 1e-12)
            << "iteration " << iter << " side " << side << " axis " << k;
        ASSERT_GE(got.lo[k], exact.lo[k] - slack)
            << "iteration " << iter << " side " << side << " axis " << k;
        ASSERT_LE(got.hi[k], exact.hi[k] + slack)
            << "iteration " << iter << " side " << side << " axis " << k;
      }
      ++checked;
      multi_axis += shrunk_other > 0;
    }
  }
  EXPECT_GT(checked, 4000);
  EXPECT_GT(multi_axis, 1000);
}

TEST(SbvhSplit, BoxesAreRoundedOutward) {
  // A plane at an odd float position through an oblique triangle: the piece's bounds in
  // double must lie inside the float boxes.
  const Triangle t = MakeTriangle({0.1, 0.2, 0.3}, {0.9, 0.35, 0.7}, {0.4, 0.95, 0.15}, 0);
  Bounds3 box;
  for (const float* p : {t.v0, t.v1, t.v2}) box.Extend(p);
  const float pos = 0.3333333f;
  Bounds3 left, right;
  SplitTriangleBox(t, box, 0, pos, left, right);
  // The edge v0-v1 crosses x = pos at y = 0.2 + (pos - 0.1) / 0.8 * 0.15 (in double).
  const double y = 0.2f + (double(pos) - 0.1f) / (0.9f - 0.1f) * (0.35f - 0.2f);
  EXPECT_LE(left.lo[1], y);
  EXPECT_GE(right.hi[0], 0.9f);
  EXPECT_LE(right.lo[1], y);
}

TEST_F(Sbvh, OneTriangle) {
  const std::vector<Triangle> tris = {MakeTriangle({0, 0, 0}, {1, 0, 0}, {0, 1, 0}, 7)};
  const GeometryChunk c = ConstructSbvh(device_, tris);
  ASSERT_EQ(c.nodes.size(), 1u);
  EXPECT_EQ(c.nodes[0].count[0], 1u);
  EXPECT_EQ(c.nodes[0].child[0], 0u);
  EXPECT_EQ(c.nodes[0].count[1], 0u);
  EXPECT_EQ(c.nodes[0].child[1], kInvalidIndex);
  EXPECT_EQ(c.refs, std::vector<std::uint32_t>{0});
  EXPECT_EQ(c.triangles[0].prim_id, 7u);
  CheckSbvh(c, tris);
  EXPECT_FLOAT_EQ(c.bounds.hi[0], 1.0f);
  device_.ThrowIfError("one triangle");
}

TEST_F(Sbvh, EmptyAndTwoTriangles) {
  const GeometryChunk empty = ConstructSbvh(device_, {});
  ASSERT_EQ(empty.nodes.size(), 1u);
  EXPECT_EQ(empty.nodes[0].child[0], kInvalidIndex);
  EXPECT_TRUE(empty.refs.empty());
  const std::vector<Triangle> two = {MakeTriangle({0, 0, 0}, {1, 0, 0}, {0, 1, 0}, 0),
                                     MakeTriangle({5, 5, 5}, {6, 5, 5}, {5, 6, 5}, 1)};
  const GeometryChunk c = ConstructSbvh(device_, two);
  CheckSbvh(c, two);
}

TEST_F(Sbvh, RandomSoupIsValidAndTracesLikeBruteForce) {
  const std::vector<Triangle> tris = RandomSoup(3000, 1, 0.04);
  const GeometryChunk c = ConstructSbvh(device_, tris);
  CheckSbvh(c, tris);
  CheckRays(c, tris, 2000, 11);
  EXPECT_GT(c.nodes.size(), 3000u / kSbvhMaxLeafSize / 2);
}

TEST_F(Sbvh, CrossingDiagonalSliversGetSpatialSplits) {
  const std::vector<Triangle> tris = DiagonalSlivers(400, 2);
  const GeometryChunk c = ConstructSbvh(device_, tris);
  CheckSbvh(c, tris, 10);
  std::vector<int> refs_per_triangle(c.triangles.size(), 0);
  for (std::uint32_t r : c.refs) ++refs_per_triangle[r];
  const int split =
      int(std::count_if(refs_per_triangle.begin(), refs_per_triangle.end(), [](int n) { return n > 1; }));
  std::printf("[ sbvh ] slivers: %zu triangles, %zu refs, %d triangles split, %zu nodes\n",
              c.triangles.size(), c.refs.size(), split, c.nodes.size());
  EXPECT_GT(c.refs.size(), tris.size()) << "spatial splits expected";
  EXPECT_GT(split, 10);
  EXPECT_LE(c.refs.size(), tris.size() * kSbvhSplitFactor);
  CheckRays(c, tris, 2000, 12);
}

// A chunk's build anchored to a larger scene box (split_reference): the same triangles, a
// valid tree that traces like brute force, for a reference far larger than the chunk (the
// anchor alone in a child of the root) and one a few times larger (where it may land deeper:
// it is then left out of its leaf and the boxes refitted, which CheckSbvh's containment checks
// see). Spatial splits are still found where the overlap is large against the scene.
TEST_F(Sbvh, SplitReferenceKeepsTheTreeValid) {
  // Plus a small cluster beyond the soup's far corner, near where the anchor goes: grouping it
  // with the anchor costs less than a root box spanning both, so the anchor lands below the
  // root for the smaller references.
  std::vector<Triangle> soup = RandomSoup(3000, 5, 0.04);
  for (Triangle t : RandomSoup(40, 6, 0.01)) {
    for (float* v : {t.v0, t.v1, t.v2})
      for (int k = 0; k < 3; ++k) v[k] = 1.4f + 0.05f * v[k];
    t.prim_id = std::uint32_t(soup.size());
    soup.push_back(t);
  }
  for (const double scale : {2.0, 3.0, 8.0, 1000.0}) {
    Bounds3 reference;
    const float lo[3] = {0, 0, 0}, hi[3] = {float(scale), float(scale), float(scale)};
    reference.Extend(lo);
    reference.Extend(hi);
    const GeometryChunk c = ConstructSbvh(device_, soup, reference);
    SCOPED_TRACE("reference scale " + std::to_string(scale));
    CheckSbvh(c, soup);
    CheckRays(c, soup, 1000, 14);
    EXPECT_TRUE(std::all_of(c.refs.begin(), c.refs.end(), [&](std::uint32_t r) { return r < soup.size(); }));
  }
  const std::vector<Triangle> slivers = DiagonalSlivers(400, 2);
  Bounds3 scene;
  const float lo[3] = {0, 0, 0}, hi[3] = {4, 4, 4};
  scene.Extend(lo);
  scene.Extend(hi);
  const GeometryChunk c = ConstructSbvh(device_, slivers, scene);
  CheckSbvh(c, slivers, 10);
  CheckRays(c, slivers, 1000, 15);
  EXPECT_GT(c.refs.size(), slivers.size()) << "spatial splits expected";
  EXPECT_LE(c.refs.size(), slivers.size() * kSbvhSplitFactor);
}

// A chunk of at least kSbvhSmallInputMinTriangles triangles gets a reference large enough that
// nodes of fewer than kSbvhSpatialSplitMinNodeTriangles triangles' area are not searched
// (sbvh.h): with its own box and with a scene box hardly larger, the tree stays valid, traces
// like brute force and still finds spatial splits where slivers cross.
TEST_F(Sbvh, SmallInputRuleKeepsTheTreeValid) {
  std::vector<Triangle> tris = RandomSoup(kSbvhSmallInputMinTriangles + 1000, 7, 0.03);
  for (Triangle t : DiagonalSlivers(300, 8)) {
    t.prim_id = std::uint32_t(tris.size());
    tris.push_back(t);
  }
  Bounds3 scene;
  const float lo[3] = {-0.1f, -0.1f, -0.1f}, hi[3] = {1.2f, 1.2f, 1.2f};
  scene.Extend(lo);
  scene.Extend(hi);
  for (const Bounds3& reference : {Bounds3{}, scene}) {
    const GeometryChunk c = ConstructSbvh(device_, tris, reference);
    CheckSbvh(c, tris, 3);
    CheckRays(c, tris, 1000, 16);
    EXPECT_GT(c.refs.size(), tris.size()) << "spatial splits expected";
    EXPECT_LE(c.refs.size(), tris.size() * kSbvhSplitFactor);
  }
}

// The reference decides where Embree searches spatial splits, at a cost: on the bunny, 1,000x
// the chunk's area leaves far fewer references than the chunk's own box (which searches at
// every level) and barely changes the SAH cost (traversal 1, intersection 1).
double SahCost(const GeometryChunk& c) {
  auto area = [](const Box& b) {
    const double dx = b.hi[0] - b.lo[0], dy = b.hi[1] - b.lo[1], dz = b.hi[2] - b.lo[2];
    return dx < 0 || dy < 0 || dz < 0 ? 0.0 : dx * dy + dy * dz + dz * dx;
  };
  Box root = SlotBox(c.nodes[0], 0);
  const Box b1 = SlotBox(c.nodes[0], 1);
  for (int k = 0; k < 3; ++k)
    root.lo[k] = std::min(root.lo[k], b1.lo[k]), root.hi[k] = std::max(root.hi[k], b1.hi[k]);
  double cost = 1.0;
  for (const BvhNode& n : c.nodes)
    for (int s = 0; s < 2; ++s)
      if (n.count[s] > 0 || n.child[s] != kInvalidIndex)
        cost += area(SlotBox(n, s)) / area(root) * (n.count[s] > 0 ? n.count[s] : 1.0);
  return cost;
}

TEST_F(Sbvh, FlatAndDuplicateGeometry) {
  // All triangles in the plane z = 0.5 (zero-extent boxes on one axis) ...
  std::vector<Triangle> flat = RandomSoup(500, 3, 0.05);
  for (Triangle& t : flat) t.v0[2] = t.v1[2] = t.v2[2] = 0.5f;
  const GeometryChunk c = ConstructSbvh(device_, flat);
  CheckSbvh(c, flat);
  CheckRays(c, flat, 1000, 13);
  // ... and 300 copies of one triangle (no split separates them).
  std::vector<Triangle> dup(300, MakeTriangle({0, 0, 0}, {1, 0, 0}, {0, 1, 1}, 0));
  for (std::uint32_t i = 0; i < dup.size(); ++i) dup[i].prim_id = i;
  const GeometryChunk d = ConstructSbvh(device_, dup);
  CheckSbvh(d, dup);
}

TEST_F(Sbvh, NonFiniteVertexIsBadInput) {
  std::vector<Triangle> tris = RandomSoup(10, 4, 0.1);
  tris[3].v1[1] = std::nanf("");
  try {
    ConstructSbvh(device_, tris);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadInput);
    EXPECT_NE(std::string(e.what()).find("triangle 3"), std::string::npos) << e.what();
  }
}

TEST(SbvhDevice, BadConfigurationBecomesAnError) {
  EXPECT_THROW(EmbreeDevice("threads=notanumber,verbose=banana,isa=nonsense_isa"), Error);
}

// A minimal reader for the shared bunny (binary little-endian PLY, float xyz, uchar/int faces).
bool LoadBinaryPly(const std::filesystem::path& path, std::vector<Triangle>& tris) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  std::string line;
  std::size_t vertices = 0, faces = 0, vertex_props = 0;
  bool binary_le = false, in_vertex = false;
  while (std::getline(in, line)) {
    std::istringstream ls(line);
    std::string w;
    ls >> w;
    if (w == "format") binary_le = line.find("binary_little_endian") != std::string::npos;
    if (w == "element") {
      std::string what;
      std::size_t n;
      ls >> what >> n;
      in_vertex = what == "vertex";
      (in_vertex ? vertices : faces) = n;
    }
    if (w == "property" && in_vertex) {
      std::string type;
      ls >> type;
      if (type != "float") return false;
      ++vertex_props;
    }
    if (w == "property" && !in_vertex && line.find("list uchar int") == std::string::npos) return false;
    if (w == "end_header") break;
  }
  if (!binary_le || vertex_props < 3) return false;
  std::vector<float> v(vertices * vertex_props);
  in.read(reinterpret_cast<char*>(v.data()), std::streamsize(v.size() * sizeof(float)));
  for (std::size_t f = 0; f < faces && in; ++f) {
    unsigned char n = 0;
    in.read(reinterpret_cast<char*>(&n), 1);
    std::vector<std::int32_t> idx(n);
    in.read(reinterpret_cast<char*>(idx.data()), std::streamsize(n * sizeof(std::int32_t)));
    for (int k = 1; k + 1 < n; ++k) {
      const std::int32_t c[3] = {idx[0], idx[k], idx[k + 1]};
      V3 p[3];
      for (int j = 0; j < 3; ++j) {
        if (c[j] < 0 || std::size_t(c[j]) >= vertices) return false;
        const float* q = &v[std::size_t(c[j]) * vertex_props];
        p[j] = {q[0], q[1], q[2]};
      }
      const V3 nrm = Cross(Sub(p[1], p[0]), Sub(p[2], p[0]));
      if (Dot(nrm, nrm) > 0) tris.push_back(MakeTriangle(p[0], p[1], p[2], std::uint32_t(tris.size())));
    }
  }
  return bool(in);
}

TEST_F(Sbvh, BunnyBuildTime) {
#ifndef OOC_SHARED_DIR
  GTEST_SKIP() << "OOC_SHARED_DIR not defined";
#else
  const std::filesystem::path ply = std::filesystem::path(OOC_SHARED_DIR) / "scenes/bunny-raw/bunny.ply";
  std::vector<Triangle> tris;
  if (!std::filesystem::exists(ply) || !LoadBinaryPly(ply, tris)) GTEST_SKIP() << "no readable " << ply;
  ASSERT_GT(tris.size(), 60000u);
  const auto t0 = std::chrono::steady_clock::now();
  const GeometryChunk c = ConstructSbvh(device_, tris);
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  std::printf("[ sbvh ] bunny: %zu triangles, %zu refs, %zu nodes, build %.1f ms\n", tris.size(),
              c.refs.size(), c.nodes.size(), ms);
  // The same chunk anchored to a box of 1,000x its area (about a 300-chunk scene's).
  Bounds3 reference = c.bounds;
  for (int k = 0; k < 3; ++k) reference.hi[k] = reference.lo[k] + 31.6f * (c.bounds.hi[k] - c.bounds.lo[k]);
  const auto t1 = std::chrono::steady_clock::now();
  const GeometryChunk a = ConstructSbvh(device_, tris, reference);
  const double ms_anchored =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t1).count();
  std::printf("[ sbvh ] bunny anchored: %zu refs, %zu nodes, build %.1f ms; SAH %.4f (chunk box %.4f)\n",
              a.refs.size(), a.nodes.size(), ms_anchored, SahCost(a), SahCost(c));
  CheckSbvh(a, tris, 3);
  EXPECT_LT(a.refs.size(), c.refs.size());
  EXPECT_LT(SahCost(a), SahCost(c) * 1.001);
  EXPECT_GE(c.refs.size(), tris.size());
  CheckSbvh(c, tris, 3);
  // Rays through the bunny's bounds (it is not in the unit cube: map the ray box onto it).
  std::mt19937 rng(21);
  std::uniform_real_distribution<double> u(-0.1, 1.1), d(-1, 1);
  int hits = 0;
  for (int i = 0; i < 150; ++i) {
    V3 o{u(rng), u(rng), u(rng)};
    o = {c.bounds.lo[0] + o.x * (c.bounds.hi[0] - c.bounds.lo[0]),
         c.bounds.lo[1] + o.y * (c.bounds.hi[1] - c.bounds.lo[1]),
         c.bounds.lo[2] + o.z * (c.bounds.hi[2] - c.bounds.lo[2])};
    const Triangle& t = tris[rng() % tris.size()];
    const Ray r{o, Sub(Vertex(t, 0), o)};
    const Hit want = BruteForce(r, tris), got = Traverse(r, c);
    hits += want.prim != kInvalidIndex;
    EXPECT_EQ(want.t, got.t) << "ray " << i;
  }
  EXPECT_GT(hits, 100);
#endif
}

}  // namespace
}  // namespace ooc::prep
