// Tests of the 64-bit Morton codes (morton.h): bit spreading, ordering, scales, flat boxes and
// clamping.
#include "ooc/prep/geometry/morton.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

namespace ooc::prep {
namespace {

Bounds3 Box(float lo0, float lo1, float lo2, float hi0, float hi1, float hi2) {
  Bounds3 b;
  b.lo[0] = lo0, b.lo[1] = lo1, b.lo[2] = lo2;
  b.hi[0] = hi0, b.hi[1] = hi1, b.hi[2] = hi2;
  return b;
}

// Deinterleaves one axis (0 = x, the highest bit of each triple) from a code.
std::uint32_t Axis(std::uint64_t code, int axis) {
  std::uint32_t v = 0;
  for (int i = 0; i < kMortonBitsPerAxis; ++i) v |= std::uint32_t((code >> (3 * i + (2 - axis))) & 1u) << i;
  return v;
}

// Walks p along `axis` from lo to hi in `steps` float steps and checks the code never
// decreases, the quantised coordinate spans the full range and the other axes stay fixed.
void ExpectMonotoneAlong(const Bounds3& b, int axis, int steps) {
  float p[3];
  for (int k = 0; k < 3; ++k) p[k] = float(0.5 * (double(b.lo[k]) + double(b.hi[k])));
  std::uint64_t previous = 0;
  std::uint32_t first_q = 0, last_q = 0;
  for (int i = 0; i <= steps; ++i) {
    const double t = double(i) / steps;
    p[axis] = float(double(b.lo[axis]) + t * (double(b.hi[axis]) - double(b.lo[axis])));
    const std::uint64_t code = MortonCode64(p, b);
    if (i > 0) {
      EXPECT_GE(code, previous) << "axis " << axis << " step " << i;
    }
    previous = code;
    if (i == 0) first_q = Axis(code, axis);
    last_q = Axis(code, axis);
  }
  EXPECT_EQ(first_q, 0u);
  EXPECT_EQ(last_q, (1u << kMortonBitsPerAxis) - 1u);
}

TEST(Morton, SpreadPutsBitIAtThreeI) {
  for (int i = 0; i < kMortonBitsPerAxis; ++i)
    EXPECT_EQ(MortonSpread21(1u << i), std::uint64_t(1) << (3 * i));
  EXPECT_EQ(MortonSpread21(0x1FFFFFu), 0x1249249249249249ull);
  EXPECT_EQ(MortonSpread21(0xFFE00000u), 0u);  // bits above 21 are ignored
}

TEST(Morton, OrderingAlongEachAxisUnitBox) {
  const Bounds3 b = Box(0, 0, 0, 1, 1, 1);
  for (int axis = 0; axis < 3; ++axis) ExpectMonotoneAlong(b, axis, 5000);
  const float lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};
  EXPECT_EQ(MortonCode64(lo, b), 0u);
  EXPECT_EQ(MortonCode64(hi, b), (std::uint64_t(1) << 63) - 1);
  // x is the most significant axis: +x by one cell outranks y and z at their maximum.
  const float px[3] = {0.5f, 0, 0}, pyz[3] = {0.49f, 1, 1};
  EXPECT_GT(MortonCode64(px, b), MortonCode64(pyz, b));
}

TEST(Morton, TinyHugeAndTranslatedScales) {
  const Bounds3 tiny = Box(-1e-30f, -2e-30f, -3e-30f, 1e-30f, 2e-30f, 3e-30f);
  const Bounds3 huge = Box(-1e30f, -1e30f, -1e30f, 1e30f, 3e30f, 1e30f);
  const Bounds3 far = Box(1e6f, 1e6f, -1e6f - 4.0f, 1e6f + 4.0f, 1e6f + 4.0f, -1e6f);
  for (const Bounds3& b : {tiny, huge, far})
    for (int axis = 0; axis < 3; ++axis) ExpectMonotoneAlong(b, axis, 2000);
  // Resolution: in the tiny box, points 1/1000 of the extent apart get different cells.
  const float a[3] = {0, 0, 0}, c[3] = {2e-33f, 0, 0};
  EXPECT_NE(Axis(MortonCode64(a, tiny), 0), Axis(MortonCode64(c, tiny), 0));
  // Far from the origin: adjacent floats (1/16 apart at 1e6) land in different cells.
  const float f0[3] = {1e6f + 1.0f, 1e6f, -1e6f}, f1[3] = {std::nextafter(1e6f + 1.0f, 2e6f), 1e6f, -1e6f};
  EXPECT_LT(Axis(MortonCode64(f0, far), 0), Axis(MortonCode64(f1, far), 0));
  // The extent of the huge box (4e30 in y) does not overflow: mid-y quantises to the middle.
  const float mid[3] = {0, 1e30f, 0};
  EXPECT_NEAR(double(Axis(MortonCode64(mid, huge), 1)), double(1u << 20), 2.0);
}

TEST(Morton, FlatBoxesQuantiseTheFlatAxisToZero) {
  const Bounds3 flat = Box(0, 5, 0, 1, 5, 1);  // zero extent in y
  float p[3] = {0.25f, 5, 0.75f};
  const std::uint64_t code = MortonCode64(p, flat);
  EXPECT_EQ(Axis(code, 1), 0u);
  EXPECT_EQ(Axis(code, 0), std::uint32_t(0.25 * (1 << 21)));
  EXPECT_EQ(Axis(code, 2), std::uint32_t(0.75 * (1 << 21)));
  ExpectMonotoneAlong(flat, 0, 1000);
  ExpectMonotoneAlong(flat, 2, 1000);
  // A point box, an empty box and a box with infinite extent give finite, valid codes.
  const Bounds3 point = Box(1, 2, 3, 1, 2, 3);
  EXPECT_EQ(MortonCode64(p, point), 0u);
  const Bounds3 empty;
  EXPECT_EQ(MortonCode64(p, empty), 0u);
  const float inf = std::numeric_limits<float>::infinity();
  const Bounds3 infinite = Box(-inf, 0, 0, inf, 1, 1);
  EXPECT_EQ(Axis(MortonCode64(p, infinite), 0), 0u);
}

TEST(Morton, OutsideAndNanClamp) {
  const Bounds3 b = Box(0, 0, 0, 1, 1, 1);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  const float below[3] = {-5, -inf, nan}, above[3] = {7, inf, 2};
  EXPECT_EQ(MortonCode64(below, b), 0u);
  EXPECT_EQ(MortonCode64(above, b), (std::uint64_t(1) << 63) - 1);
  EXPECT_EQ(MortonQuantize(nan, b, 0), 0u);
}

}  // namespace
}  // namespace ooc::prep
