// COMPUTEBOUNDINGSHAFT (seed Algorithm 2 lines 9-10): the bounding shaft of two boxes after
// Haines & Wallace, "Shaft culling for efficient ray-cast radiosity" (1994): the convex hull of
// the two boxes, represented as their union box plus the planes that connect them.
//
// The shaft answers one question conservatively: could a segment from a point of box A to a
// point of box B pass through a given box (a mesh chunk's AABB)? It may say "yes" for a box
// outside the hull; it never says "no" for a box that such a segment passes through. CGAL's
// exact predicates decide which facets form the hull, and each facet plane is rounded outward
// with rigorous interval arithmetic, so float rounding cannot shrink the shaft.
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

// COMPUTEBOUNDINGSHAFT(a, b): the shaft of the two boxes. Handles every degenerate input: flat
// boxes (zero extent on any axes), points, touching, overlapping, nested and identical boxes.
// When the 16 corners do not span 3D (all coplanar) the shaft is the union box alone, still a
// superset of the hull. An empty box contributes nothing (the shaft of a box and an empty box
// is that box; of two empty boxes, the empty shaft). A non-finite coordinate gives the
// unbounded shaft (everything is potentially inside). Safe on any input.
Shaft ComputeBoundingShaft(const Bounds3& a, const Bounds3& b);

// Conservative shaft-vs-box test: false only when `box` is certainly disjoint from the convex
// hull of the shaft's two boxes (outside the union box, or entirely outside one connecting
// plane, with the plane evaluation's rounding error accounted for). An empty box is outside.
bool ShaftOverlapsBox(const Shaft& shaft, const Bounds3& box);

}  // namespace ooc::prep
