// Tests of COMPUTEBOUNDINGSHAFT (shaft.h): conservativeness against brute-force
// segment-triangle intersection in double on random and degenerate box pairs, and that the
// shaft does cull.
#include "ooc/prep/view/shaft.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <random>

namespace ooc::prep {
namespace {

using Vec = std::array<double, 3>;

Vec Sub(const Vec& a, const Vec& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
Vec Cross(const Vec& a, const Vec& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
double Dot(const Vec& a, const Vec& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

// Möller-Trumbore in double; a hit must be inside the triangle by a relative margin, so a
// grazing miss rounded into a "hit" cannot fail the test.
bool SegmentHitsTriangle(const Vec& p, const Vec& q, const std::array<Vec, 3>& tri) {
  const Vec dir = Sub(q, p);
  const Vec e1 = Sub(tri[1], tri[0]), e2 = Sub(tri[2], tri[0]);
  const Vec h = Cross(dir, e2);
  const double det = Dot(e1, h);
  const double scale = std::sqrt(Dot(e1, e1) * Dot(e2, e2) * Dot(dir, dir));
  if (!(std::fabs(det) > 1e-12 * scale)) return false;
  const double inv = 1.0 / det;
  const Vec s = Sub(p, tri[0]);
  const double u = Dot(s, h) * inv;
  const Vec qv = Cross(s, e1);
  const double v = Dot(dir, qv) * inv;
  const double t = Dot(e2, qv) * inv;
  constexpr double kMargin = 1e-7;
  return u > kMargin && v > kMargin && u + v < 1 - kMargin && t >= 0 && t <= 1;
}

Bounds3 TriangleBounds(const std::array<Vec, 3>& tri) {
  Bounds3 b;
  for (const Vec& v : tri) {
    const float f[3] = {float(v[0]), float(v[1]), float(v[2])};
    b.Extend(f);
  }
  return b;
}

enum class Kind { kGeneral, kFlat, kOverlapping, kTouching, kNested, kIdentical, kPoints, kFar };

struct Generator {
  std::mt19937_64 rng;
  double offset, scale;
  double U(double lo = 0, double hi = 1) { return std::uniform_real_distribution<double>(lo, hi)(rng); }
  float F(double x) { return float(offset + scale * x); }

  Bounds3 Box(double cx, double cy, double cz, double size) {
    Bounds3 b;
    const double c[3] = {cx, cy, cz};
    for (int k = 0; k < 3; ++k) {
      const double half = size * U(0.05, 1);
      b.lo[k] = F(c[k] - half);
      b.hi[k] = F(c[k] + half);
    }
    return b;
  }

  std::pair<Bounds3, Bounds3> Pair(Kind kind) {
    Bounds3 a = Box(U(-2, 2), U(-2, 2), U(-2, 2), U(0.1, 1));
    Bounds3 b = Box(U(-2, 2), U(-2, 2), U(-2, 2), U(0.1, 1));
    switch (kind) {
      case Kind::kGeneral:
        break;
      case Kind::kFar:
        b = Box(U(20, 30), U(-30, 30), U(-3, 3), U(0.1, 2));
        break;
      case Kind::kFlat: {
        // Zero extent on one to three axes of one or both boxes.
        for (Bounds3* box : {&a, &b})
          for (int k = 0; k < 3; ++k)
            if (U() < 0.5) box->hi[k] = box->lo[k];
        break;
      }
      case Kind::kOverlapping:
        for (int k = 0; k < 3; ++k)
          b.lo[k] = (a.lo[k] + a.hi[k]) * 0.5f, b.hi[k] = a.hi[k] + (a.hi[k] - a.lo[k]);
        break;
      case Kind::kTouching: {
        const int k = int(rng() % 3);
        const float width = b.hi[k] - b.lo[k];
        b.lo[k] = a.hi[k];
        b.hi[k] = a.hi[k] + width;
        break;
      }
      case Kind::kNested:
        for (int k = 0; k < 3; ++k) {
          b.lo[k] = a.lo[k] + (a.hi[k] - a.lo[k]) * 0.25f;
          b.hi[k] = a.lo[k] + (a.hi[k] - a.lo[k]) * 0.5f;
        }
        if (U() < 0.5) std::swap(a, b);
        break;
      case Kind::kIdentical:
        b = a;
        break;
      case Kind::kPoints:
        for (int k = 0; k < 3; ++k) a.hi[k] = a.lo[k];
        if (U() < 0.7)
          for (int k = 0; k < 3; ++k) b.hi[k] = b.lo[k];
        break;
    }
    return {a, b};
  }

  // A point of the box; often on its boundary, where the hull is tight.
  Vec PointIn(const Bounds3& box) {
    Vec p;
    for (int k = 0; k < 3; ++k) {
      const double r = U();
      const double t = r < 0.2 ? 0.0 : r < 0.4 ? 1.0 : U();
      p[k] = double(box.lo[k]) + t * (double(box.hi[k]) - double(box.lo[k]));
    }
    return p;
  }
};

struct Counts {
  int hits = 0, rejected = 0, triangles = 0;
};

void CheckPair(Generator& g, const Bounds3& a, const Bounds3& b, Counts& counts, const char* label) {
  const Shaft shaft = ComputeBoundingShaft(a, b);
  std::vector<std::pair<Vec, Vec>> segments;
  for (int i = 0; i < 48; ++i) segments.push_back({g.PointIn(a), g.PointIn(b)});
  Bounds3 hull_box = a;
  hull_box.Extend(b);
  double extent = 0;
  for (int k = 0; k < 3; ++k) extent = std::max(extent, double(hull_box.hi[k]) - double(hull_box.lo[k]));
  extent = std::max(extent, g.scale * 1e-3);
  for (int t = 0; t < 160; ++t) {
    std::array<Vec, 3> tri;
    if (t % 2 == 0) {
      // A small triangle around a point of a segment: often hit, sometimes only just.
      const auto& [p, q] = segments[std::size_t(t / 2) % segments.size()];
      const double s = g.U();
      const Vec x = {p[0] + s * (q[0] - p[0]), p[1] + s * (q[1] - p[1]), p[2] + s * (q[2] - p[2])};
      const double r = extent * g.U(0.01, 0.3);
      for (auto& v : tri)
        for (int k = 0; k < 3; ++k) v[k] = double(float(x[k] + r * g.U(-1, 1)));
    } else {
      // A random triangle around the union box, often outside the hull.
      for (auto& v : tri)
        for (int k = 0; k < 3; ++k) {
          const double c =
              double(hull_box.lo[k]) + g.U(-0.5, 1.5) * (double(hull_box.hi[k]) - double(hull_box.lo[k]));
          v[k] = double(float(c + extent * 0.2 * g.U(-1, 1)));
        }
    }
    ++counts.triangles;
    const Bounds3 box = TriangleBounds(tri);
    const bool inside = ShaftOverlapsBox(shaft, box);
    if (!inside) ++counts.rejected;
    for (const auto& [p, q] : segments) {
      if (!SegmentHitsTriangle(p, q, tri)) continue;
      ++counts.hits;
      ASSERT_TRUE(inside) << label
                          << ": a segment from A to B hits a triangle whose box the shaft rejects; A=("
                          << a.lo[0] << "," << a.lo[1] << "," << a.lo[2] << ")-(" << a.hi[0] << "," << a.hi[1]
                          << "," << a.hi[2] << ") B=(" << b.lo[0] << "," << b.lo[1] << "," << b.lo[2] << ")-("
                          << b.hi[0] << "," << b.hi[1] << "," << b.hi[2] << ")";
      break;
    }
  }
}

TEST(Shaft, ConservativeOnRandomAndDegenerateBoxPairs) {
  const Kind kinds[] = {Kind::kGeneral, Kind::kFlat,      Kind::kOverlapping, Kind::kTouching,
                        Kind::kNested,  Kind::kIdentical, Kind::kPoints,      Kind::kFar};
  const char* names[] = {"general", "flat",      "overlapping", "touching",
                         "nested",  "identical", "points",      "far"};
  const double offsets[] = {0.0, 1e6, -3.7e5};
  const double scales[] = {1.0, 1e-4, 1e3};
  Counts total;
  for (double offset : offsets)
    for (double scale : scales) {
      Generator g{std::mt19937_64(std::uint64_t(offset) * 31 + std::uint64_t(scale * 1e4)), offset, scale};
      for (int kind = 0; kind < 8; ++kind) {
        Counts counts;
        for (int rep = 0; rep < 6; ++rep) {
          const auto [a, b] = g.Pair(kinds[kind]);
          CheckPair(g, a, b, counts, names[kind]);
          if (HasFatalFailure()) return;
        }
        total.hits += counts.hits;
        total.rejected += counts.rejected;
        total.triangles += counts.triangles;
      }
    }
  // The test has teeth: many triangles were hit (and so had to be kept) and many were culled.
  EXPECT_GT(total.hits, total.triangles / 10);
  EXPECT_GT(total.rejected, total.triangles / 20);
}

Bounds3 MakeBox(float x0, float y0, float z0, float x1, float y1, float z1) {
  Bounds3 b;
  const float lo[3] = {x0, y0, z0}, hi[3] = {x1, y1, z1};
  b.Extend(lo);
  b.Extend(hi);
  return b;
}

TEST(Shaft, RejectsClearlySeparatedBoxes) {
  const Bounds3 a = MakeBox(0, 0, 0, 1, 1, 1), b = MakeBox(10, 10, 0, 11, 11, 1);
  const Shaft shaft = ComputeBoundingShaft(a, b);
  EXPECT_FALSE(shaft.planes.empty());
  // Outside the union box.
  EXPECT_FALSE(ShaftOverlapsBox(shaft, MakeBox(0, 0, 5, 1, 1, 6)));
  EXPECT_FALSE(ShaftOverlapsBox(shaft, MakeBox(-5, -5, 0, -4, -4, 1)));
  // Inside the union box but off the diagonal: only the connecting planes cull these.
  EXPECT_FALSE(ShaftOverlapsBox(shaft, MakeBox(9, 0, 0, 10, 1, 1)));
  EXPECT_FALSE(ShaftOverlapsBox(shaft, MakeBox(0, 9, 0, 1, 10, 1)));
  // On the diagonal, touching the shaft, and the end boxes themselves: kept.
  EXPECT_TRUE(ShaftOverlapsBox(shaft, MakeBox(5, 5, 0.4f, 5.5f, 5.5f, 0.6f)));
  EXPECT_TRUE(ShaftOverlapsBox(shaft, a));
  EXPECT_TRUE(ShaftOverlapsBox(shaft, b));
  EXPECT_TRUE(ShaftOverlapsBox(shaft, MakeBox(-1, -1, -1, 20, 20, 20)));  // contains both
  EXPECT_FALSE(ShaftOverlapsBox(shaft, Bounds3{}));                       // empty box
}

TEST(Shaft, SeparatedBoxesFarFromTheOriginAndTiny) {
  // The same configuration at 1e6 and scaled by 1e-4: rounding must not break culling.
  const float o = 1e6f, s = 1e-1f;  // 0.1 steps are still representable at 1e6 (ulp 0.0625)
  const Bounds3 a = MakeBox(o, o, o, o + s, o + s, o + s);
  const Bounds3 b = MakeBox(o + 10 * s, o + 10 * s, o, o + 11 * s, o + 11 * s, o + s);
  const Shaft shaft = ComputeBoundingShaft(a, b);
  EXPECT_FALSE(ShaftOverlapsBox(shaft, MakeBox(o + 9 * s, o, o, o + 10 * s, o + s, o + s)));
  EXPECT_TRUE(ShaftOverlapsBox(shaft, MakeBox(o + 5 * s, o + 5 * s, o, o + 6 * s, o + 6 * s, o + s)));
  const float t = 1e-4f;
  const Bounds3 c = MakeBox(0, 0, 0, t, t, t), d = MakeBox(10 * t, 10 * t, 0, 11 * t, 11 * t, t);
  const Shaft tiny = ComputeBoundingShaft(c, d);
  EXPECT_FALSE(ShaftOverlapsBox(tiny, MakeBox(9 * t, 0, 0, 10 * t, t, t)));
  EXPECT_TRUE(ShaftOverlapsBox(tiny, MakeBox(5 * t, 5 * t, 0, 6 * t, 6 * t, t)));
}

TEST(Shaft, DegenerateInputs) {
  const Bounds3 a = MakeBox(0, 0, 0, 1, 1, 1);
  // Nested: the shaft is the outer box.
  const Shaft nested = ComputeBoundingShaft(a, MakeBox(0.2f, 0.2f, 0.2f, 0.3f, 0.3f, 0.3f));
  EXPECT_TRUE(ShaftOverlapsBox(nested, MakeBox(0.9f, 0.9f, 0.9f, 2, 2, 2)));
  EXPECT_FALSE(ShaftOverlapsBox(nested, MakeBox(1.1f, 0, 0, 2, 1, 1)));
  // Two points: the hull is a segment; the planes cut the union box down around it.
  const Shaft points = ComputeBoundingShaft(MakeBox(0, 0, 0, 0, 0, 0), MakeBox(1, 1, 1, 1, 1, 1));
  EXPECT_TRUE(ShaftOverlapsBox(points, MakeBox(0.5f, 0.5f, 0.5f, 0.5f, 0.5f, 0.5f)));
  EXPECT_FALSE(ShaftOverlapsBox(points, MakeBox(2, 2, 2, 3, 3, 3)));
  EXPECT_FALSE(ShaftOverlapsBox(points, MakeBox(0.85f, 0.1f, 0.45f, 0.9f, 0.15f, 0.5f)));
  // Coplanar flat boxes (a flat scene): culls within the plane and off it.
  const Shaft flat = ComputeBoundingShaft(MakeBox(0, 0, 0, 1, 1, 0), MakeBox(5, 5, 0, 6, 6, 0));
  EXPECT_TRUE(ShaftOverlapsBox(flat, MakeBox(3, 3, 0, 3, 3, 0)));
  EXPECT_FALSE(ShaftOverlapsBox(flat, MakeBox(3, 3, 0.1f, 4, 4, 1)));
  EXPECT_FALSE(ShaftOverlapsBox(flat, MakeBox(5, 0, 0, 5.5f, 0.5f, 0)));
  // Touching boxes: the shared face is inside.
  const Shaft touching = ComputeBoundingShaft(a, MakeBox(1, 0.25f, 0.25f, 2, 0.75f, 0.75f));
  EXPECT_TRUE(ShaftOverlapsBox(touching, MakeBox(1, 0.5f, 0.5f, 1, 0.5f, 0.5f)));
  EXPECT_FALSE(ShaftOverlapsBox(touching, MakeBox(1.9f, 0.9f, 0.0f, 2.0f, 1.0f, 0.1f)));
  // Identical boxes, an empty box, and non-finite input.
  EXPECT_TRUE(ShaftOverlapsBox(ComputeBoundingShaft(a, a), MakeBox(0.5f, 0.5f, 0.5f, 3, 3, 3)));
  EXPECT_FALSE(ShaftOverlapsBox(ComputeBoundingShaft(a, a), MakeBox(1.5f, 0, 0, 3, 3, 3)));
  EXPECT_TRUE(ShaftOverlapsBox(ComputeBoundingShaft(a, Bounds3{}), MakeBox(0.5f, 0.5f, 0.5f, 3, 3, 3)));
  EXPECT_FALSE(ShaftOverlapsBox(ComputeBoundingShaft(Bounds3{}, Bounds3{}), a));
  Bounds3 nan_box = a;
  nan_box.hi[1] = std::nanf("");
  const Shaft unbounded = ComputeBoundingShaft(a, nan_box);
  EXPECT_TRUE(unbounded.unbounded);
  EXPECT_TRUE(ShaftOverlapsBox(unbounded, MakeBox(100, 100, 100, 101, 101, 101)));
}

}  // namespace
}  // namespace ooc::prep
