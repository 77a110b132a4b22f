// Format 1.5's compact light blocks (EncodeCompactLightBlock, docs/format.md §1.9.1): the tree
// survives, every bound stays a bound of the leaves as they decode, and bad blocks are refused.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>

#include "ooc/format/chunks.h"
#include "ooc/format/error.h"
#include "test_data.h"

namespace ooc {
namespace {

using test::ExpectError;

// A light tree as ExtractLightBlock lays one out (pre-order, child 0 first) over random VPLs:
// positions in a box far from the origin, normals around a few directions, energies over six
// orders of magnitude, bounces 0..3; nodes with the tight box and the cone of their normals.
LightTree RandomTree(std::uint32_t n, std::uint32_t seed, bool with_spot = false) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  LightTree t;
  for (std::uint32_t i = 0; i < n; ++i) {
    const float scale = std::pow(10.0f, -6.0f * u(rng));
    const float e[3] = {scale * u(rng), scale * u(rng), scale * (0.1f + u(rng))};
    const float p[3] = {1000.0f + 7.0f * u(rng), -3.0f + 0.01f * u(rng), 250.0f * u(rng)};
    float nn[3] = {u(rng) - 0.5f, u(rng) - 0.5f, (i % 3 == 0 ? -1.0f : 1.0f) * (0.5f + u(rng))};
    const float len = std::sqrt(nn[0] * nn[0] + nn[1] * nn[1] + nn[2] * nn[2]);
    for (float& x : nn) x /= len;
    if (i % 17 == 5) nn[0] = nn[1] = nn[2] = 0.0f;  // an isotropic point light
    if (with_spot && i == n / 2) nn[0] = 3.5f, nn[1] = 0.9f, nn[2] = 1234.0f;
    t.leaf_energy.insert(t.leaf_energy.end(), e, e + 3);
    t.leaf_position.insert(t.leaf_position.end(), p, p + 3);
    t.leaf_normal.insert(t.leaf_normal.end(), nn, nn + 3);
    t.leaf_bounce.push_back(i % 4);
  }
  test::BuildPreOrderLightTree(
      t,
      [&](std::uint32_t a, std::uint32_t b) {
        return a + 1 + std::uint32_t(u(rng) * float(b - a - 1)) % (b - a - 1);
      },
      [&](std::uint32_t j, std::uint32_t a, std::uint32_t b) {
        double axis[3] = {0, 0, 0};
        bool all = false;
        for (std::uint32_t i = a; i < b; ++i) {
          const float* nn = &t.leaf_normal[3 * i];
          all |= nn[0] * nn[0] + nn[1] * nn[1] + nn[2] * nn[2] < 0.25f || nn[0] >= 2.0f;
          for (int k = 0; k < 3; ++k) axis[k] += nn[k];
        }
        const double len = std::sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]);
        double cos_min = 1;
        for (std::uint32_t i = a; i < b && len > 0; ++i) {
          const float* nn = &t.leaf_normal[3 * i];
          cos_min = std::min(cos_min, (axis[0] * nn[0] + axis[1] * nn[1] + axis[2] * nn[2]) / len);
        }
        const float cone[4] = {len > 0 ? float(axis[0] / len) : 0.0f, len > 0 ? float(axis[1] / len) : 0.0f,
                               len > 0 ? float(axis[2] / len) : 1.0f,
                               with_spot && all ? -3.0f : (all || len == 0 ? -2.0f : float(cos_min) - 1e-6f)};
        std::memcpy(&t.node_cone[4 * j], cone, sizeof cone);
      });
  return t;
}

// The leaves under a node's reference, as [first, first + count).
std::pair<std::uint32_t, std::uint32_t> Leaves(const LightTree& t, std::uint32_t j) {
  return {t.node_index[2 * (t.leaf_count() + j) + 1], t.node_leaf_count[j]};
}

TEST(CompactLightBlock, KeepsTheTreeAndBoundsItsDecodedLeaves) {
  for (std::uint32_t n : {2u, 3u, 5u, 64u, 1000u, 4097u}) {
    const LightTree t = RandomTree(n, n);
    const std::vector<std::byte> bytes = EncodeCompactLightBlock(t);
    EXPECT_EQ(bytes.size(), CompactLightBlockPayloadBytes(n, n - 1, true, false));
    const LightTree d = DecodeLightTree(bytes, "compact");
    // Structure, positions and the bounce's zero-ness exactly.
    EXPECT_EQ(d.root, t.root);
    EXPECT_EQ(d.flags, t.flags);
    EXPECT_EQ(d.node_children, t.node_children);
    EXPECT_EQ(d.node_leaf_count, t.node_leaf_count);
    EXPECT_EQ(d.node_index, t.node_index);
    EXPECT_EQ(d.leaf_position, t.leaf_position);
    ASSERT_EQ(d.leaf_bounce.size(), n);
    for (std::uint32_t i = 0; i < n; ++i) EXPECT_EQ(d.leaf_bounce[i], t.leaf_bounce[i] != 0 ? 1u : 0u) << i;
    // Leaf energies: each channel within 2^-9 of the leaf's largest (RGB9E5), up to the block's
    // range (2^-39 of its brightest leaf's largest channel).
    float brightest = 0;
    for (float e : t.leaf_energy) brightest = std::max(brightest, e);
    for (std::uint32_t i = 0; i < n; ++i) {
      const float* e = &t.leaf_energy[3 * i];
      const float largest = std::max({e[0], e[1], e[2]});
      for (int k = 0; k < 3; ++k)
        EXPECT_LE(std::fabs(d.leaf_energy[3 * i + k] - e[k]),
                  largest / 512.0f * 1.001f + brightest * 0x1p-39f)
            << "leaf " << i;
    }
    // Leaf normals: within 2e-4 rad of the true ones; the zero normal stays zero.
    for (std::uint32_t i = 0; i < n; ++i) {
      const float* a = &t.leaf_normal[3 * i];
      const float* b = &d.leaf_normal[3 * i];
      if (a[0] == 0 && a[1] == 0 && a[2] == 0) {
        EXPECT_TRUE(b[0] == 0 && b[1] == 0 && b[2] == 0) << i;
        continue;
      }
      const double c[3] = {double(a[1]) * b[2] - double(a[2]) * b[1],
                           double(a[2]) * b[0] - double(a[0]) * b[2],
                           double(a[0]) * b[1] - double(a[1]) * b[0]};
      const double angle = std::atan2(std::sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]),
                                      double(a[0]) * b[0] + double(a[1]) * b[1] + double(a[2]) * b[2]);
      EXPECT_LT(angle, 2e-4) << i;
    }
    for (std::uint32_t j = 0; j < n - 1; ++j) {
      const auto [first, count] = Leaves(d, j);
      double sum[3] = {0, 0, 0};
      for (std::uint32_t i = first; i < first + count; ++i) {
        for (int k = 0; k < 3; ++k) sum[k] += d.leaf_energy[3 * i + k];
        // The decoded box holds every leaf (and the true box), rounded outward by at most two
        // steps of the block's box.
        for (int k = 0; k < 3; ++k) {
          EXPECT_LE(d.node_bounds[6 * j + k], d.leaf_position[3 * i + k]) << j;
          EXPECT_GE(d.node_bounds[6 * j + 3 + k], d.leaf_position[3 * i + k]) << j;
        }
        // The decoded cone holds every decoded cosine leaf's normal.
        const float* c = &d.node_cone[4 * j];
        const float* nn = &d.leaf_normal[3 * i];
        if (c[3] >= -1.0f && nn[0] * nn[0] + nn[1] * nn[1] + nn[2] * nn[2] > 0.25f) {
          EXPECT_GE(double(c[0]) * nn[0] + double(c[1]) * nn[1] + double(c[2]) * nn[2], double(c[3]))
              << "node " << j << " leaf " << i;
        }
      }
      for (int k = 0; k < 3; ++k) {
        EXPECT_LE(d.node_bounds[6 * j + k], t.node_bounds[6 * j + k]);
        EXPECT_GE(d.node_bounds[6 * j + 3 + k], t.node_bounds[6 * j + 3 + k]);
        const float extent = t.node_bounds[6 * (t.root) + 3 + k] - t.node_bounds[6 * t.root + k];
        EXPECT_LE(t.node_bounds[6 * j + k] - d.node_bounds[6 * j + k], 2 * extent / 65535 + 1e-3f);
        EXPECT_LE(d.node_bounds[6 * j + 3 + k] - t.node_bounds[6 * j + 3 + k], 2 * extent / 65535 + 1e-3f);
        // Node energy: the decoded leaves' sum, rounded up.
        EXPECT_GE(double(d.node_energy[3 * j + k]), sum[k]) << j;
        EXPECT_LE(double(d.node_energy[3 * j + k]), sum[k] * (1 + 1e-6)) << j;
      }
      // Codes below -1 ("all directions", "refine") stay as they are.
      if (t.node_cone[4 * j + 3] < -1.0f) {
        EXPECT_EQ(d.node_cone[4 * j + 3], t.node_cone[4 * j + 3]);
      }
    }
    // About half the full layout's bytes (past the arrays' 256-byte padding).
    if (n >= 1000) {
      EXPECT_LT(double(bytes.size()), 0.52 * double(EncodeLightTree(t).size())) << n;
    }
  }
}

TEST(CompactLightBlock, SpotLightsKeepFloatNormals) {
  const LightTree t = RandomTree(100, 3, /*with_spot=*/true);
  const std::vector<std::byte> bytes = EncodeCompactLightBlock(t);
  const layout::LightTreeHeader h = DecodeLightTreeHeader(bytes, "spot");
  EXPECT_NE(h.flags & layout::kLightTreeRawNormals, 0u);
  EXPECT_EQ(bytes.size(), CompactLightBlockPayloadBytes(100, 99, true, true));
  EXPECT_EQ(DecodeLightTree(bytes, "spot").leaf_normal, t.leaf_normal);
}

TEST(CompactLightBlock, SingleLeafAndNoBounces) {
  LightTree t = test::MakeLightTree(1);
  const LightTree d = DecodeLightTree(EncodeCompactLightBlock(t), "one");
  EXPECT_EQ(d.root, t.root);
  EXPECT_EQ(d.leaf_energy, t.leaf_energy);  // (1, 0.5, 0): exact in RGB9E5
  EXPECT_FALSE(d.has_leaf_bounce());
  const LightTree e = DecodeLightTree(EncodeCompactLightBlock(test::MakeLightTree(9)), "nine");
  EXPECT_EQ(e.node_children, test::MakeLightTree(9).node_children);
}

TEST(CompactLightBlock, Rejections) {
  const std::vector<std::byte> good = EncodeCompactLightBlock(RandomTree(40, 7));
  const layout::LightTreeHeader h = DecodeLightTreeHeader(good, "c");
  for (std::size_t len = 0; len < good.size(); len += 7)
    ExpectError([&] { DecodeLightTree(std::span(good).first(len), "c"); }, ExitCode::kBadInput, {"c"});
  auto corrupt = [&](std::size_t off, std::uint32_t v, const char* what) {
    std::vector<std::byte> b = good;
    std::memcpy(b.data() + off, &v, 4);
    ExpectError([&] { DecodeLightTree(b, "c"); }, ExitCode::kBadInput, {what});
  };
  corrupt(h.node_children_offset, 39, "out of range");                // child 1 of node 0: node 39
  corrupt(h.node_children_offset + 4, 5, "first leaf");               // node 0's first leaf
  corrupt(h.node_children_offset + 4, 0x80000000u | 3, "");           // child 0 a wrong leaf
  corrupt(h.node_children_offset + 8 * 38, 0, "");                    // a cycle back to the root
  corrupt(48, 512, "node_index offset");                              // a node_index offset
  corrupt(h.node_leaf_count_offset + 24, 0xFF800000u, "not finite");  // energy scale -inf
  corrupt(h.node_leaf_count_offset + 12, 0xBF800000u, "negative box step");
  corrupt(h.node_energy_offset, 0xBF800000u, "negative");  // node energy -1
}

}  // namespace
}  // namespace ooc
