// 64-bit Morton codes of points quantised in a bounding box (the paper's "Out-of-core Data
// Preparation": elements are sorted by
// their spatial Morton code [Pantaleoni and Luebke 2010] before READCHUNK cuts them into
// chunks). Used by OUTOFCORESORTTRIANGLES, OUTOFCORESORTVPL and the top-level HLBVH.
#pragma once

#include <cstdint>

#include "ooc/format/chunks.h"

namespace ooc::prep {

inline constexpr int kMortonBitsPerAxis = 21;

// Quantises one coordinate of p to 21 bits in [bounds.lo[axis], bounds.hi[axis]].
// The arithmetic is double precision, so 1e-30-sized and 1e30-sized boxes and boxes far from
// the origin quantise as well as a unit box. Points outside the box clamp to its faces; NaN
// clamps to the low face; an axis with zero, negative (empty box) or non-finite extent
// quantises to 0. Safe on any input.
std::uint32_t MortonQuantize(float p, const Bounds3& bounds, int axis);

// The 63-bit Morton code of p in bounds: 21 bits per axis interleaved, x in the highest bit
// of each triple (bit 62 is x's top bit, bit 61 y's, bit 60 z's). Monotone along each axis:
// moving p towards +x (y, z fixed) never decreases the code. Safe on any input (see above).
std::uint64_t MortonCode64(const float p[3], const Bounds3& bounds);

// Spreads the low 21 bits of v so that bit i lands at bit 3i.
std::uint64_t MortonSpread21(std::uint32_t v);

}  // namespace ooc::prep
