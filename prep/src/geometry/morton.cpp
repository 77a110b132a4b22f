// Morton codes for OUTOFCORESORTTRIANGLES / OUTOFCORESORTVPL and CONSTRUCTHIGHLEVELHLBVH.
#include "ooc/prep/geometry/morton.h"

#include <cmath>

namespace ooc::prep {

std::uint32_t MortonQuantize(float p, const Bounds3& bounds, int axis) {
  constexpr std::uint32_t kMax = (1u << kMortonBitsPerAxis) - 1u;
  // Double precision: hi - lo of a float box never overflows or loses the small extent of a
  // box far from the origin, and (p - lo) / extent stays exact enough for 21 bits.
  const double lo = bounds.lo[axis];
  const double extent = double(bounds.hi[axis]) - lo;
  if (!(extent > 0.0) || !std::isfinite(extent)) return 0;
  const double t = (double(p) - lo) / extent;
  if (!(t > 0.0)) return 0;  // also NaN
  if (t >= 1.0) return kMax;
  const double q = t * double(1u << kMortonBitsPerAxis);
  const auto qi = static_cast<std::uint32_t>(q);
  return qi > kMax ? kMax : qi;
}

std::uint64_t MortonSpread21(std::uint32_t v) {
  std::uint64_t x = v & 0x1FFFFFu;
  x = (x | (x << 32)) & 0x001F00000000FFFFull;
  x = (x | (x << 16)) & 0x001F0000FF0000FFull;
  x = (x | (x << 8)) & 0x100F00F00F00F00Full;
  x = (x | (x << 4)) & 0x10C30C30C30C30C3ull;
  x = (x | (x << 2)) & 0x1249249249249249ull;
  return x;
}

std::uint64_t MortonCode64(const float p[3], const Bounds3& bounds) {
  return (MortonSpread21(MortonQuantize(p[0], bounds, 0)) << 2) |
         (MortonSpread21(MortonQuantize(p[1], bounds, 1)) << 1) |
         MortonSpread21(MortonQuantize(p[2], bounds, 2));
}

}  // namespace ooc::prep
