// COMPUTEBOUNDINGSHAFT (Algorithm 2 of the paper): the shaft of Haines & Wallace, "Shaft culling for
// efficient ray-cast radiosity" (1994), between two boxes: the union ("extent") box plus one
// plane per union-box edge whose two faces belong to different boxes.
//
// Construction: a face of the union box belongs to box X when X reaches strictly farther than
// the other box Y in that direction. For each pair of axes (i, j), signs (si, sj) and each
// ordering (X, Y), if X owns the si face of axis i and Y owns the sj face of axis j, the plane
// parallel to the third axis through X's edge (e_X(i,si), e_X(j,sj)) and Y's edge
// (e_Y(i,si), e_Y(j,sj)) bounds both boxes: its normal is (si*|dj|, sj*|di|) in (i, j), and
// both edges are the extreme points of their boxes along it. Union box ∩ these half-spaces
// contains the convex hull of the two boxes, so every segment from A to B lies inside it.
//
// Robustness: the edge coordinates are floats, but their differences and the plane offset are
// evaluated in CGAL's interval arithmetic (CGAL::Interval_nt, directed rounding), and the plane
// is rounded outward over the union box: with n' the midpoint normal and [n] the certified one,
// every x of the shaft satisfies n'.x <= sup([n].p + sum_k |n'_k - [n_k]| max|x_k|) =: d'.
// Float rounding can therefore only enlarge the shaft, never shrink it. Degenerate inputs need
// no special case: flat boxes and points are boxes with equal bounds, and when no face is
// owned strictly (nested, identical, touching along the owner's faces) the shaft is the union
// box, which is then the exact hull.
#include "ooc/prep/view/shaft.h"

#include <CGAL/Interval_nt.h>

#include <algorithm>
#include <cmath>

namespace ooc::prep {
namespace {

// Unprotected intervals: ComputeBoundingShaft sets the rounding mode once for all of them.
using Interval = CGAL::Interval_nt<false>;

bool Finite(const Bounds3& b) {
  for (int k = 0; k < 3; ++k)
    if (!std::isfinite(b.lo[k]) || !std::isfinite(b.hi[k])) return false;
  return true;
}

// The extreme coordinate of `box` along axis k in direction s (+1: hi, -1: lo).
double Extreme(const Bounds3& box, int k, int s) { return s > 0 ? double(box.hi[k]) : double(box.lo[k]); }

// X owns the s face of axis k of the union box: it reaches strictly farther than Y.
bool Owns(const Bounds3& x, const Bounds3& y, int k, int s) {
  return s > 0 ? x.hi[k] > y.hi[k] : x.lo[k] < y.lo[k];
}

// The plane through P = X's edge and Q = Y's edge in the (i, j) plane, rounded outward over
// `box` (the union box). Returns false when its normal is not certified nonzero.
bool EdgePlane(double pi, double pj, double qi, double qj, int i, int j, int si, int sj, const Bounds3& box,
               ShaftPlane& plane) {
  // n_i = si * sj * (qj - pj) >= 0 * si, n_j = si * sj * (pi - qi) >= 0 * sj.
  const double sign = double(si * sj);
  const Interval ni = (Interval(qj) - pj) * sign;
  const Interval nj = (Interval(pi) - qi) * sign;
  if (!(ni.inf() > 0 || ni.sup() < 0) && !(nj.inf() > 0 || nj.sup() < 0)) return false;
  plane.n[0] = plane.n[1] = plane.n[2] = 0;
  plane.n[i] = 0.5 * ni.inf() + 0.5 * ni.sup();
  plane.n[j] = 0.5 * nj.inf() + 0.5 * nj.sup();
  Interval d = ni * pi + nj * pj;
  const Interval* exact[2] = {&ni, &nj};
  const int axes[2] = {i, j};
  for (int t = 0; t < 2; ++t) {
    const int k = axes[t];
    const double m = std::max(std::fabs(double(box.lo[k])), std::fabs(double(box.hi[k])));
    const Interval diff = Interval(plane.n[k]) - *exact[t];
    d += Interval(std::max(std::fabs(diff.inf()), std::fabs(diff.sup()))) * m;
  }
  plane.d = d.sup();
  return std::isfinite(plane.d);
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
  // Upward rounding for the interval arithmetic below (restored on return). Plain double
  // operations in this scope round upward too, which only moves the midpoint normal n'.
  CGAL::Protect_FPU_rounding<true> rounding;
  const Bounds3* boxes[2] = {&a, &b};
  for (int i = 0; i < 3; ++i)
    for (int j = i + 1; j < 3; ++j)
      for (int si = -1; si <= 1; si += 2)
        for (int sj = -1; sj <= 1; sj += 2)
          for (int order = 0; order < 2; ++order) {
            const Bounds3& x = *boxes[order];
            const Bounds3& y = *boxes[1 - order];
            if (!Owns(x, y, i, si) || !Owns(y, x, j, sj)) continue;
            ShaftPlane plane;
            if (EdgePlane(Extreme(x, i, si), Extreme(x, j, sj), Extreme(y, i, si), Extreme(y, j, sj), i, j,
                          si, sj, shaft.box, plane))
              shaft.planes.push_back(plane);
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
