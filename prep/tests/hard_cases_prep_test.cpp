// The prep-only hard cases: light-tree energy sums against double precision
// (energies over 16 decades, 10^6 tiny VPLs), zero-size clusters of coincident VPLs, and
// bounding shafts between touching, flat and 1-ulp-apart boxes (the shapes the random property
// test in shaft_test.cpp does not construct on purpose).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <random>
#include <vector>

#include "ooc/format/chunks.h"
#include "ooc/prep/lights/light_tree.h"
#include "ooc/prep/view/shaft.h"

namespace ooc::prep {
namespace {

bool IsLeaf(std::uint32_t ref) { return IsLightLeafRef(ref); }

// Walks the tree: for every internal node, the double sum of its leaves' energies, the leaves'
// position bounds and the leaf count; checks the stored values against them. Returns the depth.
int CheckSums(const LightTree& t, double rel_tol) {
  int max_depth = 0;
  std::function<void(std::uint32_t, int, double*, Bounds3*, std::uint32_t*)> walk =
      [&](std::uint32_t ref, int depth, double* e, Bounds3* b, std::uint32_t* n) {
        max_depth = std::max(max_depth, depth);
        if (IsLeaf(ref)) {
          const std::uint32_t i = LightRefIndex(ref);
          for (int k = 0; k < 3; ++k) e[k] = t.leaf_energy[3 * i + k];
          b->Extend(&t.leaf_position[3 * i]);
          *n = 1;
          return;
        }
        double e0[3], e1[3];
        Bounds3 b0, b1;
        std::uint32_t n0 = 0, n1 = 0;
        walk(t.node_children[2 * ref], depth + 1, e0, &b0, &n0);
        walk(t.node_children[2 * ref + 1], depth + 1, e1, &b1, &n1);
        for (int k = 0; k < 3; ++k) {
          e[k] = e0[k] + e1[k];
          ASSERT_NEAR(t.node_energy[3 * ref + k], e[k], rel_tol * e[k]) << "node " << ref;
        }
        b->Extend(b0);
        b->Extend(b1);
        for (int k = 0; k < 3; ++k) {
          // Bounds valid (lo <= hi, also for zero-size clusters) and containing every leaf.
          ASSERT_LE(t.node_bounds[6 * ref + k], t.node_bounds[6 * ref + 3 + k]) << "node " << ref;
          ASSERT_LE(t.node_bounds[6 * ref + k], b->lo[k]) << "node " << ref;
          ASSERT_GE(t.node_bounds[6 * ref + 3 + k], b->hi[k]) << "node " << ref;
        }
        *n = n0 + n1;
        ASSERT_EQ(t.node_leaf_count[ref], *n);
      };
  double e[3];
  Bounds3 b;
  std::uint32_t n = 0;
  walk(t.root, 0, e, &b, &n);
  EXPECT_EQ(n, t.leaf_count());
  return max_depth;
}

// VPL energies from 1e-8 to 1e8 W in random order and positions: every node's energy is its
// leaves' double-precision sum rounded once (float: 6e-8 relative; asked: 1e-4).
TEST(HardCasesLightTree, EnergiesOverSixteenDecadesSumLikeDouble) {
  std::mt19937 rng(6);
  std::uniform_real_distribution<float> u(-1, 1);
  std::vector<Vpl> v;
  for (int i = 0; i < 17 * 60; ++i) {
    const float e = std::pow(10.0f, float(i % 17 - 8));
    v.push_back(Vpl{{u(rng), u(rng), u(rng)}, {0, 1, 0}, {e, e * 0.5f, e * 2.0f}});
  }
  std::shuffle(v.begin(), v.end(), rng);
  const LightTree t = ConstructKdTree(v);
  ValidateLightTree(t, "span");
  CheckSums(t, 1.2e-7);
  double total = 0;
  for (const Vpl& x : v) total += x.energy[0];
  EXPECT_NEAR(t.node_energy[0], total, 1e-7 * total);
  // A subtree made only of the tiny ones keeps its tiny energy (no absorption by big ones).
  double smallest = 1e30;
  for (std::uint32_t j = 0; j < t.internal_count(); ++j)
    smallest = std::min<double>(smallest, t.node_energy[3 * j]);
  EXPECT_LT(smallest, 1e-6);
}

// 10^6 tiny VPLs (1e-12 W each, the power of a dim emitter split a million ways): the root is
// the double sum to 1e-7 relative (a float running sum drifts by ~1e-5, see the property).
TEST(HardCasesLightTree, MillionTinyVplsSumLikeDouble) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0, 1);
  std::vector<Vpl> v(1000000);
  double total = 0;
  float naive = 0;
  for (auto& x : v) {
    const float e = 1e-12f * (0.5f + u(rng));
    x = Vpl{{u(rng), u(rng), 0.0f}, {0, 0, 1}, {e, e, e}};
    total += e;
    naive += e;
  }
  const LightTree t = ConstructKdTree(v);
  EXPECT_NEAR(t.node_energy[0], total, 1e-7 * total);
  // For the record: how far a plain float running sum drifts on the same data.
  ::testing::Test::RecordProperty("naive_float_rel_error", std::to_string(std::fabs(naive - total) / total));
  // The high-level tree over chunk summaries sums in double too: split into 16 chunks.
  std::vector<LightChunkSummary> chunks;
  for (int c = 0; c < 16; ++c) {
    const LightTree ct = ConstructKdTree(std::span<const Vpl>(v).subspan(c * 62500, 62500));
    chunks.push_back(SummarizeLightTree(ct));
  }
  const LightTree top = ConstructHighLevelKdTree(chunks);
  EXPECT_NEAR(top.node_energy[0], total, 1e-6 * total);
}

// Coincident positions in bulk, mixed with a second coincident group and zero energies: every
// node's box is valid (lo <= hi; zero-size below a group) and contains its leaves, the depth
// stays logarithmic, and the sums hold.
TEST(HardCasesLightTree, CoincidentGroupsAndZeroEnergyClusters) {
  std::vector<Vpl> v;
  for (int i = 0; i < 3000; ++i) v.push_back(Vpl{{0.25f, 0.5f, 1e6f}, {0, 0, 1}, {float(i % 5), 1, 1}});
  for (int i = 0; i < 1000; ++i) v.push_back(Vpl{{-3, 2, 1e6f}, {0, 0, 0}, {0, 0, 0}});
  const LightTree t = ConstructKdTree(v);
  ValidateLightTree(t, "coincident");
  const int depth = CheckSums(t, 1.2e-7);
  EXPECT_LE(depth, 13);  // ceil(log2 4000) + 1
  // Some internal node is a zero-size cluster.
  bool zero_size = false;
  for (std::uint32_t j = 0; j < t.internal_count() && !zero_size; ++j)
    zero_size = t.node_bounds[6 * j] == t.node_bounds[6 * j + 3] &&
                t.node_bounds[6 * j + 1] == t.node_bounds[6 * j + 4];
  EXPECT_TRUE(zero_size);
}

// ---------------------------------------------------------------------------------------------
// Shafts.

Bounds3 Box(float x0, float y0, float z0, float x1, float y1, float z1) {
  Bounds3 b;
  const float lo[3] = {x0, y0, z0}, hi[3] = {x1, y1, z1};
  b.Extend(lo);
  b.Extend(hi);
  return b;
}

// Every point of every segment between the corners (and face centres) of a and b is in their
// hull; the smallest float box around it must be accepted by the shaft. Also flat query boxes
// (a face of the union box squeezed to zero thickness) through those points.
void ExpectConservative(const Bounds3& a, const Bounds3& b, const char* label) {
  const Shaft s = ComputeBoundingShaft(a, b);
  auto points = [](const Bounds3& x) {
    std::vector<std::array<double, 3>> p;
    for (int c = 0; c < 8; ++c)
      p.push_back({double((c & 1) ? x.hi[0] : x.lo[0]), double((c & 2) ? x.hi[1] : x.lo[1]),
                   double((c & 4) ? x.hi[2] : x.lo[2])});
    p.push_back({0.5 * (double(x.lo[0]) + x.hi[0]), 0.5 * (double(x.lo[1]) + x.hi[1]),
                 0.5 * (double(x.lo[2]) + x.hi[2])});
    return p;
  };
  int checked = 0;
  for (const auto& pa : points(a))
    for (const auto& pb : points(b))
      for (double t : {0.0, 1e-7, 0.25, 0.5, 0.75, 1 - 1e-7, 1.0}) {
        Bounds3 q;
        for (int k = 0; k < 3; ++k) {
          const double x = pa[k] + t * (pb[k] - pa[k]);
          const float f = float(x);
          q.lo[k] = double(f) <= x ? f : std::nextafter(f, -3.4e38f);
          q.hi[k] = double(f) >= x ? f : std::nextafter(f, 3.4e38f);
        }
        ASSERT_TRUE(ShaftOverlapsBox(s, q)) << label << ": hull point rejected at t=" << t;
        // A flat slab through the point, spanning the union box in x and z.
        Bounds3 slab = q;
        slab.lo[0] = s.box.lo[0];
        slab.hi[0] = s.box.hi[0];
        slab.lo[2] = s.box.lo[2];
        slab.hi[2] = s.box.hi[2];
        ASSERT_TRUE(ShaftOverlapsBox(s, slab)) << label << ": flat slab through a hull point rejected";
        ++checked;
      }
  EXPECT_GT(checked, 500) << label;
}

TEST(HardCasesShaft, TouchingFlatAndUlpApartBoxesAreConservative) {
  for (float o : {0.0f, 1e6f, -3.7e5f}) {
    const float s = o == 0.0f ? 1.0f : 64.0f;  // keep the boxes resolvable at 1e6 (ulp 0.0625)
    // Corner-touching cubes.
    ExpectConservative(Box(o, o, o, o + s, o + s, o + s),
                       Box(o + s, o + s, o + s, o + 2 * s, o + 2 * s, o + 2 * s), "corner touching");
    // Edge-touching cubes.
    ExpectConservative(Box(o, o, o, o + s, o + s, o + s), Box(o + s, o + s, o, o + 2 * s, o + 2 * s, o + s),
                       "edge touching");
    // Perpendicular flat boxes sharing an edge (an L), and two parallel flat boxes stacked.
    ExpectConservative(Box(o, o, o, o + s, o + s, o), Box(o + s, o, o, o + s, o + s, o + s),
                       "L of flat boxes");
    ExpectConservative(Box(o, o, o, o + s, o + s, o),
                       Box(o + 0.5f * s, o + 0.5f * s, o + s, o + 2 * s, o + 2 * s, o + s),
                       "parallel flat boxes");
    // Flat boxes: a segment (two flat axes) against a face.
    ExpectConservative(Box(o, o, o, o + s, o, o), Box(o, o + s, o + s, o + s, o + 2 * s, o + s),
                       "segment vs face");
    // Boxes whose faces differ by one ulp: nearly-degenerate connecting planes.
    const float e = std::nextafter(o + s, 3.4e38f);
    ExpectConservative(Box(o, o, o, o + s, o + s, o + s), Box(e, o, o, o + 2 * s, e, e), "one ulp apart");
    ExpectConservative(Box(o, o, o, o + s, o + s, o + s), Box(o, e, o, e, o + 3 * s, o + s), "one ulp wider");
    // Overlapping boxes that share a face plane and overlap in a thin sliver.
    ExpectConservative(Box(o, o, o, o + s, o + s, o + s),
                       Box(std::nextafter(o + s, -3.4e38f), o, o, o + 3 * s, o + s, o + 2 * s),
                       "sliver overlap");
  }
}

TEST(HardCasesShaft, StillCullsBetweenTouchingBoxes) {
  // Conservative must not mean "everything": far off the hull of two touching boxes, culled.
  const Shaft s = ComputeBoundingShaft(Box(0, 0, 0, 1, 1, 1), Box(1, 1, 0, 2, 2, 1));
  EXPECT_FALSE(ShaftOverlapsBox(s, Box(1.6f, 0.1f, 0.2f, 1.9f, 0.3f, 0.4f)));
  EXPECT_FALSE(ShaftOverlapsBox(s, Box(0.1f, 1.6f, 0.2f, 0.3f, 1.9f, 0.4f)));
  EXPECT_TRUE(ShaftOverlapsBox(s, Box(0.9f, 0.9f, 0.5f, 1.1f, 1.1f, 0.5f)));
}

}  // namespace
}  // namespace ooc::prep
