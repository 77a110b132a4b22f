// COMPUTEBOUNDINGSHAFT (Algorithm 2 of the paper, lines 9-10): the bounding shaft of two boxes after
// Haines & Wallace, "Shaft culling for efficient ray-cast radiosity" (1994): the union box of
// the two boxes plus the planes that connect them (one per union-box edge whose two faces come
// from different boxes). It contains the convex hull of the two boxes.
//
// The shaft answers one question conservatively: could a segment from a point of box A to a
// point of box B pass through a given box (a mesh chunk's AABB)? It may say "yes" for a box
// outside the hull; it never says "no" for a box that such a segment passes through. The
// connecting planes are computed in CGAL's interval arithmetic and rounded outward, and the
// box test accounts for its own rounding error, so float rounding cannot shrink the shaft
// (at 1e6 translations, at 1e-4 scales, for flat or touching boxes).
#pragma once

#include <cstdint>
#include <vector>

#include "ooc/format/chunks.h"

namespace ooc::prep {

// A half-space n.x <= d (in double).
struct ShaftPlane {
  double n[3];
  double d;
};

struct Shaft {
  Bounds3 box;                     // union of the two boxes (empty: the shaft contains nothing)
  std::vector<ShaftPlane> planes;  // connecting planes; the shaft is box ∩ all half-spaces
  bool unbounded = false;          // a non-finite input: the shaft is all of space
};

// COMPUTEBOUNDINGSHAFT(a, b): the shaft of the two boxes (at most 12 planes, typically 4-8, each
// parallel to one axis). Handles every degenerate input: flat boxes (zero extent on any axes),
// points, touching, overlapping, nested and identical boxes (no plane is needed when neither
// box strictly owns the faces around an edge; the union box is then the exact hull). An empty
// box contributes nothing (the shaft of a box and an empty box is that box; of two empty
// boxes, the empty shaft). A non-finite coordinate gives the unbounded shaft (everything is
// potentially inside). Safe on any input; about 2 us.
Shaft ComputeBoundingShaft(const Bounds3& a, const Bounds3& b);

// Conservative shaft-vs-box test: false only when `box` is certainly disjoint from the convex
// hull of the shaft's two boxes (outside the union box, or entirely outside one connecting
// plane, with the plane evaluation's rounding error accounted for). An empty box is outside.
bool ShaftOverlapsBox(const Shaft& shaft, const Bounds3& box);

}  // namespace ooc::prep
