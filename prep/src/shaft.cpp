// COMPUTEBOUNDINGSHAFT (seed Algorithm 2): the shaft of Haines & Wallace (1994) between two
// boxes, i.e. their convex hull = union box ∩ the connecting planes.
//
// Robustness: the 16 box corners are floats, exactly representable in double. CGAL's
// quickhull with exact predicates (Epick) picks the hull facets, so no facet is missed or
// mis-oriented however thin, flat or far from the origin the boxes are. The facet planes are
// then built in interval arithmetic (CGAL::Interval_nt) and rounded outward: with n' the
// midpoint normal and [n] the certified normal interval, every x of the hull ∩ union box
// satisfies n'.x <= sup([n].p + sum_k |n'_k - [n_k]| max|x_k|) =: d'. Dropping a facet whose
// normal is not certified nonzero only enlarges the shaft.
#include "ooc/prep/shaft.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Interval_nt.h>
#include <CGAL/convex_hull_3.h>

namespace ooc::prep {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using Interval = CGAL::Interval_nt<true>;  // protected: sets the rounding mode itself

bool Finite(const Bounds3& b) {
  for (int k = 0; k < 3; ++k)
    if (!std::isfinite(b.lo[k]) || !std::isfinite(b.hi[k])) return false;
  return true;
}

// Appends the plane of hull facet (p, q, r) oriented away from `inside` (a point of the hull
// off the facet's plane), rounded outward over `box`. Returns false when the normal is not
// certified nonzero (the facet is then dropped, which is conservative).
bool FacetPlane(const Point& p, const Point& q, const Point& r, bool flip, const Bounds3& box,
                ShaftPlane& plane) {
  const Interval e1[3] = {Interval(q.x()) - p.x(), Interval(q.y()) - p.y(), Interval(q.z()) - p.z()};
  const Interval e2[3] = {Interval(r.x()) - p.x(), Interval(r.y()) - p.y(), Interval(r.z()) - p.z()};
  Interval n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2],
                   e1[0] * e2[1] - e1[1] * e2[0]};
  if (flip)
    for (auto& c : n) c = -c;
  bool certified_nonzero = false;
  for (int k = 0; k < 3; ++k) {
    plane.n[k] = 0.5 * n[k].inf() + 0.5 * n[k].sup();
    if (n[k].inf() > 0 || n[k].sup() < 0) certified_nonzero = true;
  }
  if (!certified_nonzero) return false;
  const double pc[3] = {p.x(), p.y(), p.z()};
  Interval d = n[0] * pc[0] + n[1] * pc[1] + n[2] * pc[2];
  for (int k = 0; k < 3; ++k) {
    const double m = std::max(std::fabs(double(box.lo[k])), std::fabs(double(box.hi[k])));
    const Interval diff = Interval(plane.n[k]) - n[k];
    d += Interval(std::max(std::fabs(diff.inf()), std::fabs(diff.sup()))) * m;
  }
  plane.d = d.sup();
  return std::isfinite(plane.d) && std::isfinite(plane.n[0]) && std::isfinite(plane.n[1]) &&
         std::isfinite(plane.n[2]);
}

}  // namespace

Shaft ComputeBoundingShaft(const Bounds3& a, const Bounds3& b) {
  Shaft shaft;
  if (!Finite(a) || !Finite(b)) {
    shaft.unbounded = true;
    for (int k = 0; k < 3; ++k) shaft.box.lo[k] = -INFINITY, shaft.box.hi[k] = INFINITY;
    return shaft;
  }
  if (a.empty() && b.empty()) return shaft;
  if (a.empty() || b.empty()) {
    shaft.box = a.empty() ? b : a;
    return shaft;
  }
  shaft.box = a;
  shaft.box.Extend(b);

  std::vector<Point> points;
  points.reserve(16);
  for (const Bounds3* box : {&a, &b})
    for (int c = 0; c < 8; ++c)
      points.emplace_back(double((c & 1) ? box->hi[0] : box->lo[0]),
                          double((c & 2) ? box->hi[1] : box->lo[1]),
                          double((c & 4) ? box->hi[2] : box->lo[2]));
  std::sort(points.begin(), points.end());
  points.erase(std::unique(points.begin(), points.end()), points.end());

  // The hull spans 3D only if four corners are affinely independent; otherwise (points,
  // segments, coplanar corners) the union box alone bounds it.
  if (points.size() < 4) return shaft;
  std::size_t i2 = 2;
  while (i2 < points.size() && CGAL::collinear(points[0], points[1], points[i2])) ++i2;
  if (i2 == points.size()) return shaft;
  std::size_t i3 = 1;
  while (i3 < points.size() && CGAL::coplanar(points[0], points[1], points[i2], points[i3])) ++i3;
  if (i3 == points.size()) return shaft;

  std::vector<Point> vertices;
  std::vector<std::array<std::size_t, 3>> faces;
  CGAL::convex_hull_3(points.begin(), points.end(), vertices, faces);

  std::vector<std::array<Point, 3>> accepted;
  for (const auto& f : faces) {
    const Point& p = vertices[f[0]];
    const Point& q = vertices[f[1]];
    const Point& r = vertices[f[2]];
    // Axis-aligned facets lie on the union box, which the shaft already has.
    bool axis_aligned = false;
    for (int k = 0; k < 3; ++k)
      if (p[k] == q[k] && q[k] == r[k]) axis_aligned = true;
    if (axis_aligned) continue;
    // A planar facet may be triangulated: keep one plane per supporting plane.
    bool duplicate = false;
    for (const auto& t : accepted)
      if (CGAL::coplanar(t[0], t[1], t[2], p) && CGAL::coplanar(t[0], t[1], t[2], q) &&
          CGAL::coplanar(t[0], t[1], t[2], r))
        duplicate = true;
    if (duplicate) continue;
    // Orient outward exactly: the hull lies on one side; find a corner strictly off the plane.
    CGAL::Orientation side = CGAL::COPLANAR;
    for (const Point& s : points) {
      side = CGAL::orientation(p, q, r, s);
      if (side != CGAL::COPLANAR) break;
    }
    if (side == CGAL::COPLANAR) continue;
    ShaftPlane plane;
    // orientation(p,q,r,s) > 0 means s is on the side (q-p)x(r-p) points to: the inside.
    if (FacetPlane(p, q, r, side == CGAL::POSITIVE, shaft.box, plane)) {
      shaft.planes.push_back(plane);
      accepted.push_back({p, q, r});
    }
  }
  return shaft;
}

bool ShaftOverlapsBox(const Shaft& shaft, const Bounds3& box) {
  if (shaft.unbounded) return !box.empty();
  if (box.empty() || shaft.box.empty()) return false;
  for (int k = 0; k < 3; ++k)
    if (box.hi[k] < shaft.box.lo[k] || box.lo[k] > shaft.box.hi[k]) return false;
  for (const ShaftPlane& plane : shaft.planes) {
    // The box corner deepest inside the half-space; the box is outside the plane only when
    // even that corner is, beyond the rounding error of the dot product (gamma_3 < 4e-16).
    double dot = 0, magnitude = 0;
    for (int k = 0; k < 3; ++k) {
      const double x = plane.n[k] >= 0 ? box.lo[k] : box.hi[k];
      dot += plane.n[k] * x;
      magnitude += std::fabs(plane.n[k] * x);
    }
    if (dot - 1e-15 * magnitude - 1e-300 > plane.d) return false;
  }
  return true;
}

}  // namespace ooc::prep
